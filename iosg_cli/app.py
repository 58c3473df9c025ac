"""The ``iosg`` command: a typer root with one thin module per command."""

from __future__ import annotations

import sys

import typer

from iosg_cli import __version__
from iosg_cli.commands import calibrate as calibrate_cmd
from iosg_cli.commands import plugins as plugins_cmd
from iosg_cli.commands import scenes as scenes_cmd
from iosg_cli.commands import zoo as zoo_cmd
from iosg_cli.commands.classifiers import eval_roc_command, train_classifiers_command
from iosg_cli.commands.data import gen_data_command
from iosg_cli.commands.dqn import train_dqn_command
from iosg_cli.commands.eval import eval_command
from iosg_cli.commands.eval_qmaps import eval_qmaps_command
from iosg_cli.commands.real import run_real_command
from iosg_cli.commands.similarity import eval_similarity_command
from iosg_cli.commands.tsn import eval_tsn_command, train_tsn_command, tsn_ablation_command

app = typer.Typer(
    name="iosg",
    help="Image-driven object searching and grasping: simulate scenes, run policies, report success rates.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
app.add_typer(scenes_cmd.app, name="scenes")
app.add_typer(plugins_cmd.app, name="plugins")
app.add_typer(zoo_cmd.app, name="zoo")
app.add_typer(calibrate_cmd.app, name="calibrate")
app.command("eval")(eval_command)
app.command("gen-data")(gen_data_command)
app.command("train-tsn")(train_tsn_command)
app.command("eval-tsn")(eval_tsn_command)
app.command("tsn-ablation")(tsn_ablation_command)
app.command("eval-similarity")(eval_similarity_command)
app.command("train-dqn")(train_dqn_command)
app.command("train-classifiers")(train_classifiers_command)
app.command("eval-roc")(eval_roc_command)
app.command("eval-qmaps")(eval_qmaps_command)
app.command("run-real")(run_real_command)


def _version(value: bool):
    if value:
        typer.echo(f"iosg {__version__}")
        raise typer.Exit()


@app.callback()
def root(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                      help="Print the version and exit.")):
    """iosg command-line tool."""


def _click_exception_types() -> tuple[type[BaseException], ...]:
    """Usage-error classes: typer's vendored click and, when installed, click itself."""
    types: list[type[BaseException]] = []
    try:
        from typer._click.exceptions import ClickException as vendored
        types.append(vendored)
    except ImportError:
        pass
    try:
        from click import ClickException
        types.append(ClickException)
    except ImportError:
        pass
    return tuple(types)


def main() -> None:
    """Entry point: user errors become a clear message and exit code 2."""
    from iosg_cli.errors import IosgError

    code = 0
    try:
        returned = app(prog_name="iosg", standalone_mode=False)
        if isinstance(returned, int):
            code = returned
    except IosgError as exc:
        from rich.markup import escape

        from iosg_cli.commands.ui import err_console

        err_console.print(f"[red]error:[/] {escape(str(exc))}", highlight=False)   # user text may hold [brackets]
        code = 2
    except typer.Exit as exc:
        code = exc.exit_code
    except typer.Abort:
        code = 130
    except _click_exception_types() as exc:   # usage errors: unknown command, bad or missing option
        exc.show()
        code = exc.exit_code if isinstance(exc.exit_code, int) else 2
    finally:
        from iosg_cli.sim.client import mute_native_stdout

        mute_native_stdout()
    sys.exit(code)


if __name__ == "__main__":
    main()
