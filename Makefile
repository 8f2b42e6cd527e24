# Set-up and everyday targets. `make demo` and `make test` work from a clean clone.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)
OUT     := out

.PHONY: demo examples test test-slow test-browser chromium neovim lint fuzz bench architecture clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	rm -f $(VENV)/.installed-*
	touch $(STAMP)

demo: $(STAMP)
	bash scripts/demo.sh $(BIN) $(OUT)

examples: $(STAMP)
	bash scripts/examples.sh $(BIN) $(OUT)

test: lint chromium neovim
	$(BIN)/python -m pytest -q

# The studio's tests in a real browser (docs/studio.md): headless Chromium, about two minutes.
test-browser: $(STAMP) chromium
	$(BIN)/python -m pytest -q -m browser tests/test_studio_browser.py

# Debian's Chromium for the browser tests; nothing to do when it is installed.
chromium:
	@test -x /usr/bin/chromium || (apt-get update && DEBIAN_FRONTEND=noninteractive \
		apt-get install -y chromium)

# Debian's Neovim, which tests/test_nvim.py drives against `hitabc lsp` (docs/editors.md).
neovim:
	@command -v nvim >/dev/null || (apt-get update && DEBIAN_FRONTEND=noninteractive \
		apt-get install -y neovim)

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports
	$(BIN)/mypy
	$(BIN)/hitabc fmt --check specs

fuzz: $(STAMP)
	HITABC_FUZZ_EXAMPLES=10000 $(BIN)/python -m pytest -q -m slow tests/test_fuzz.py

bench: $(STAMP)
	$(BIN)/python benchmarks/compile_bench.py
	$(BIN)/python benchmarks/runtime.py

architecture: $(STAMP)
	$(BIN)/python scripts/package_graph.py --write

clean:
	rm -rf $(VENV) $(OUT) build dist *.egg-info
