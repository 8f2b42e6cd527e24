"""The commands for editors: `lsp` (the language server) and `fmt` (the formatter). Their
modules are imported when the command runs, so no other command pays for them."""

from __future__ import annotations

import click

from hitabc.cli.app import EXIT_ERRORS, cli, command
from hitabc.core.errors import UsageError


@cli.command()
@command
def lsp() -> None:
    """Serve the Language Server Protocol on stdin/stdout (for editors; docs/editors.md)."""
    try:
        from hitabc.editor.lsp import serve
    except ImportError as e:  # the optional 'lsp' extra is not installed
        raise UsageError(
            f"the language server needs pygls and lsprotocol ({e}); install "
            "them with: pip install 'hitabc[lsp]'"
        ) from None
    serve()


@cli.command("fmt")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=True))
@click.option(
    "--check",
    "check_only",
    is_flag=True,
    help="Change nothing; list the files that would change and exit 1 if any.",
)
@command
def fmt_command(files: tuple[str, ...], check_only: bool) -> None:
    """Lay out .hitab FILES (or folders of them; '-': stdin to stdout) canonically."""
    from hitabc.editor.fmt import format_paths

    changed, failed = format_paths(files, check_only, click.echo)
    if failed or (check_only and changed):
        click.get_current_context().exit(EXIT_ERRORS)
