"""Editor support: the language server (lsp), its symbol index, the formatter (fmt) and the
Pygments lexer. Nothing here is imported by the other commands."""
