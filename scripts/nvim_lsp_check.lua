-- Drive `hitabc lsp` from a real Neovim (headless) as a user's configuration would: open a
-- .hitab file, start the server on it, wait for its diagnostics, ask for a hover, and write
-- what Neovim received as JSON. tests/test_nvim.py runs it; by hand:
--
--   HITAB_FILE=specs/formations/column.hitab HITAB_OUT=/tmp/out.json \
--     nvim --headless --clean -u NONE -l scripts/nvim_lsp_check.lua      (0.9 and later)
--   nvim --headless --clean -u NONE -c 'luafile scripts/nvim_lsp_check.lua'   (any)
--
-- Environment: HITAB_FILE (the file), HITAB_OUT (where the JSON goes), HITAB_HOVER
-- ("line,col" 0-based: where to hover); when no configuration started a client for the
-- file, HITABC (the server command, default "hitabc") and HITAB_ROOT.

local file = os.getenv("HITAB_FILE")
local out = os.getenv("HITAB_OUT")
local server = os.getenv("HITABC") or "hitabc"
local root = os.getenv("HITAB_ROOT") or vim.fn.fnamemodify(file, ":p:h")
local report = { nvim = tostring(vim.version().major .. "." .. vim.version().minor) }

local function finish()
  local f = assert(io.open(out, "w"))
  f:write(vim.fn.json_encode(report))
  f:close()
  vim.cmd("qa!")
end

vim.cmd("edit " .. vim.fn.fnameescape(file))
local bufnr = vim.api.nvim_get_current_buf()
report.filetype = vim.bo.filetype

-- The client the user's configuration attached (`-u init.lua`, as docs/editors.md sets it
-- up); without one, start it here: vim.lsp.start (0.8 and later) or, on 0.7,
-- vim.lsp.start_client and buf_attach_client.
local client_id
if vim.bo.filetype == "hitab" then -- a configuration may be starting one: wait for it
  vim.wait(10000, function()
    return next(vim.lsp.buf_get_clients(bufnr)) ~= nil
  end, 50)
end
for id, _ in pairs(vim.lsp.buf_get_clients(bufnr)) do
  client_id = id
end
report.from_config = client_id ~= nil
if client_id == nil then
  vim.bo.filetype = "hitab"
  local config = {
    name = "hitab",
    cmd = { server, "lsp" },
    root_dir = root,
    init_options = { debounce = 0 },
  }
  if vim.lsp.start then
    client_id = vim.lsp.start(config)
  else
    client_id = vim.lsp.start_client(config)
    vim.lsp.buf_attach_client(bufnr, client_id)
  end
end
report.client = client_id ~= nil

local got = vim.wait(30000, function()
  return #vim.diagnostic.get(bufnr) > 0
end, 50)
report.diagnostics = {}
for _, d in ipairs(vim.diagnostic.get(bufnr)) do
  local lsp_d = (d.user_data and d.user_data.lsp) or {}
  table.insert(report.diagnostics, {
    line = d.lnum,
    col = d.col,
    code = d.code or lsp_d.code,
    message = d.message,
    severity = d.severity,
    source = d.source or lsp_d.source,
  })
end
report.waited = got

local hover_at = os.getenv("HITAB_HOVER")
if hover_at then
  local line, col = hover_at:match("(%d+),(%d+)")
  local client = vim.lsp.get_client_by_id(client_id)
  local params = {
    textDocument = vim.lsp.util.make_text_document_params(bufnr),
    position = { line = tonumber(line), character = tonumber(col) },
  }
  local response, err = client and client.request_sync("textDocument/hover", params, 20000, bufnr)
  report.hover_error = err
  if response and response.result then
    local contents = response.result.contents
    report.hover = type(contents) == "table" and (contents.value or contents[1]) or contents
  end
end

local client = vim.lsp.get_client_by_id(client_id)
if client then
  client.stop()
  vim.wait(5000, function()
    return client.is_stopped()
  end, 50)
end
finish()
