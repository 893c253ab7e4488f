"""``nscli init``: copy shipped scenarios, or the shipped suite and its baselines, here (logic in :mod:`nscli.project`)."""

from __future__ import annotations

from pathlib import Path

import click

from .. import project


@click.command("init")
@click.argument("names", nargs=-1, metavar="[NAME]...")
@click.option("--dir", "dest", type=click.Path(file_okay=False, path_type=Path), default=Path("."), show_default=True,
              help="Project folder to copy into (scenarios/ and results/baselines/ inside it).")
@click.option("--force", is_flag=True, help="Overwrite files that exist with other content.")
def init_cmd(names: tuple[str, ...], dest: Path, force: bool) -> None:
    """Start your own scenarios or suite from the shipped ones.

    Without NAME: the shipped suite (scenarios/suite.yaml), the scenarios it names,
    their baselines (results/baselines/) and the library versions those were made with
    (results/constraints.txt, for pip install -c), so that `nscli check` runs it here.
    With NAMEs (`nscli list scenarios`): those scenarios into scenarios/, which `nscli run
    NAME` then uses before the shipped ones. Existing files with other content are
    refused (nothing is written) unless --force; identical ones are left alone.

    \b
    Example:
      nscli init                       # the suite: then `nscli check`
      nscli init panda_table           # scenarios/panda_table.yaml: edit, then `nscli run panda_table`
      nscli init slider_wall --dir my_project
    """
    copies = project.plan(list(names), dest, force)
    written = project.copy(copies, dest)
    same = len(copies) - len(written)
    for c in written:
        click.echo(f"{'replaced' if c.state == 'replace' else 'wrote'} {dest / c.target}")
    if same:
        click.echo(f"{same} file(s) already there and identical")
    where = "" if dest == Path(".") else f"cd {dest} && "
    if names:
        first = Path(copies[0].target).stem
        click.echo(f"next: edit scenarios/{first}.yaml, then `{where}nscli run {first}` (your copy is used before "
                   "the shipped scenario)")
    else:
        click.echo(f"next: `{where}nscli check` (against the copied baselines); after an intended change "
                   "`nscli check --update` and commit scenarios/ and results/baselines/ (README, \"Use it in your "
                   "project's CI\")")
