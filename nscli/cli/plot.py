"""``nscli plot``: paper-style figures (PNG and SVG) of run folders."""

from __future__ import annotations

from pathlib import Path

import click

from .. import registry
from ..errors import NscliError


def expand(paths: tuple[Path, ...]) -> list[Path]:
    """Run folders: each path itself, the method folders of a scenario folder OUT/<scenario>,
    or those of every scenario of a results folder OUT (scenarios by name, methods in order)."""
    out: list[Path] = []
    order = list(registry.methods())

    def key(d: Path) -> tuple:
        return (d.parent.name, order.index(d.name) if d.name in order else len(order), d.name)

    for p in paths:
        if not p.is_dir():
            raise NscliError(f"{p}: not a folder; give run folders OUT/<scenario>/<method>, OUT/<scenario> or OUT")
        if (p / "metrics.json").is_file():
            out.append(p)
            continue
        subs = [d for d in p.iterdir() if (d / "metrics.json").is_file()]
        if not subs:  # a results folder: its scenario folders' runs
            subs = [d for s in p.iterdir() if s.is_dir() for d in s.iterdir() if (d / "metrics.json").is_file()]
        if not subs:
            raise NscliError(f"{p}: no metrics.json in it or in its subfolders (two levels down); "
                             "run `nscli run` or `nscli compare` first")
        out += sorted(subs, key=key)
    seen: list[Path] = []
    for p in out:
        if p.resolve() not in [s.resolve() for s in seen]:
            seen.append(p)
    return seen


def _named_base(folder: Path, named: list[Path]) -> Path:
    """The deepest folder on a path the user typed (a RUN_DIR, --out) that ``folder`` lies
    below: what nscli adds below it must not be a symbolic link (nscli.writing.check_links)."""
    typed = {q for n in named for q in (n, *n.parents)}
    return next((a for a in (folder, *folder.parents) if a in typed), folder.parent)


@click.command("plot")
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for the figures [default: RUN_DIR/figures for one run, OUT/<scenario>/figures for "
                   "several runs of one scenario].")
@click.option("--only", default=None, help="Comma-separated subset of: activation, torques, leak, errors, energies.")
def plot_cmd(run_dirs: tuple[Path, ...], out: Path | None, only: str | None) -> None:
    """Write paper-style figures (PNG and SVG) of RUN_DIR folders written by `nscli run`.

    Runs of the same scenario go into the same figures (continuous vs. discontinuous
    stacked or overlaid): activation vs. z of each constraint with its shaped curve
    (2012 Fig. 3), commanded torques (2012 Fig. 7), the lower-level torque in the
    constraint direction (2012 Fig. 6), task errors (2013 Fig. 3/6) and energies per
    level (2013 Fig. 7). A scenario folder OUT/<scenario> stands for all its runs, a results folder
    OUT for those of every scenario in it.

    \b
    Example:
      nscli run scenarios/planar3_singularity.yaml --method continuous
      nscli run scenarios/planar3_singularity.yaml --method discontinuous
      nscli plot results/runs/planar3_singularity/continuous results/runs/planar3_singularity/discontinuous
    """
    from ..plots import FIGURES, FORMATS, plot_runs
    from ..recording import RunData
    from ..writing import check_output

    names = None
    if only:
        names = [s.strip() for s in only.split(",") if s.strip()]
        bad = [s for s in names if s not in FIGURES]
        if bad or not names:
            raise click.BadParameter(f"{', '.join(bad) or only!r}: choose from {', '.join(FIGURES)}", param_hint="--only")
    dirs = expand(run_dirs)
    groups: dict[str, list[tuple[Path, RunData]]] = {}
    for d in dirs:
        run = RunData.from_dir(d)
        groups.setdefault(run.name, []).append((d, run))
    folders: dict[str, tuple[Path, Path]] = {}  # name -> (figures folder, the folder the user named above it)
    for name, items in groups.items():
        if out is not None:
            folder = out / name if len(groups) > 1 else out
        elif len(items) == 1:
            folder = items[0][0] / "figures"
        else:
            same = {d.parent for d, _ in items}  # as typed; else where they are
            parents = same if len(same) == 1 else {d.resolve().parent for d, _ in items}
            folder = (parents.pop() if len(parents) == 1 else items[0][0].resolve().parent) / "figures"
        folders[name] = folder, _named_base(folder, [*run_dirs, *([out] if out is not None else [])])
    what = "--out" if out is not None else "RUN_DIR"
    for folder, base in folders.values():  # before any figure is drawn
        rel = folder.relative_to(base)
        check_output(base, children=(str(rel),) if rel.parts else (), what=what,
                     files=tuple(str(rel / f"{s}.{e}") for s in (names or FIGURES) for e in FORMATS))
    for name, items in groups.items():
        folder, base = folders[name]
        files = plot_runs([r for _, r in items], folder, names, root=base, what=what)
        click.echo(f"{name}: {len(items)} run(s) -> {folder}")
        for f in files:
            click.echo(f"  wrote {f}")
