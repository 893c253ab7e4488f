"""``nscli list``: robots, scenarios, methods, task kinds."""

from __future__ import annotations

from pathlib import Path

import click

from .. import _data, registry
from ..errors import NscliError
from ..loading import peek_yaml
from ..robot import RobotModel, load_robot_spec, robot_origins


@click.command("list")
@click.argument("what", type=click.Choice(["robots", "scenarios", "methods", "tasks"]))
@click.option("--dir", "folder", type=click.Path(file_okay=False, path_type=Path), default=_data.USER_SCENARIOS,
              show_default=True, help="Your folder of scenario files (for `list scenarios`; listed before the shipped ones).")
def list_cmd(what: str, folder: Path) -> None:
    """List robots (with joints and frames), scenarios, methods or task kinds (plugins included).

    Robots and scenarios say where each comes from: your folders first (a robots/ beside
    the scenario, NSCLI_ROBOTS, ./robots; ./scenarios or --dir), then those shipped with
    nscli. A shipped scenario runs by name from anywhere (`nscli run panda_table`);
    `nscli init NAME` copies it here to start your own.

    \b
    Example:
      nscli list robots
      nscli list scenarios --dir scenarios
    """
    if what in ("methods", "tasks"):
        table = registry.methods() if what == "methods" else registry.task_kinds()
        group = registry.METHOD_GROUP if what == "methods" else registry.TASK_GROUP
        width = 15 if what == "methods" else 22
        for k, e in table.items():
            where = "" if e.origin == "nscli" else f"  [{e.origin}]"
            click.echo(f"{k:{width}s} {e.description}{where}")
        if what == "methods":
            others = [k for k in table if k not in registry.default_methods()]
            click.echo(f"default set (compare, sweep, suite entries without `methods`): "
                       f"{', '.join(registry.default_methods())}"
                       + (f"; {', '.join(others)} only when named" if others else ""))
        for p in registry.problems():
            if p.group == group:
                click.echo(f"left out: {p.origin}: {p.message}")
    elif what == "robots":
        for name, sources in robot_origins().items():
            source, path = sources[0]
            try:
                rm = RobotModel(load_robot_spec(path))
            except NscliError as exc:
                click.echo(f"{name}: cannot load ({exc})")
                continue
            click.echo(f"{name}  ({rm.spec.description})")
            click.echo(f"  file:    {path.name} -> {rm.spec.urdf.name}")
            click.echo(f"  source:  {source} ({path.parent})"
                       + "".join(f"; hides the one in {s} ({p.parent})" for s, p in sources[1:]))
            click.echo(f"  joints:  {', '.join(rm.joint_names)}")
            click.echo(f"  frames:  {', '.join(rm.user_frames()[:12])}")
            if rm.bodies:
                links: dict[str, list[str]] = {}
                for b in rm.bodies:
                    links.setdefault(b.link, []).append("fitted" if getattr(b, "fitted", False) else b.shape.kind)
                shown = ", ".join(f"{ln} ({len(v)}{', fitted to the mesh' if 'fitted' in v else ''})"
                                  for ln, v in links.items())
                click.echo(f"  collision bodies: {len(rm.bodies)} on {shown}")
                click.echo(f"  self-collision pairs disabled by the SRDF: {len(rm.disabled_pairs)}")
            try:
                exact = rm.convex_bodies()
            except NscliError as exc:
                click.echo(f"  geometry: convex: not available ({exc})")
                exact = []
            if exact:
                meshes = sum(b.shape.kind == "mesh" for b in exact)
                click.echo(f"  geometry: convex: {len(exact)} URDF collision objects on "
                           f"{len({b.link for b in exact})} links ({meshes} meshes as convex hulls)")
    else:
        _list_scenarios(folder)


def _list_scenarios(folder: Path) -> None:
    """Your scenarios (``folder``) and the shipped ones, with where each comes from."""
    shipped = _data.scenario_files()
    mine = {} if not folder.is_dir() or _same(folder, _data.folder("scenarios")) else \
        {f.stem: f for f in sorted(folder.glob("*.yaml")) if f.name != _data.SUITE}
    for title, files in ((f"{folder}/ (yours)", mine), (f"shipped with nscli ({_data.folder('scenarios')})", shipped)):
        if not files:
            continue
        click.echo(title)
        for name, f in files.items():
            hidden = files is shipped and name in mine and _same(folder, _data.USER_SCENARIOS)
            note = f"  [`nscli run {name}` runs {folder}/{f.name}]" if hidden else ""
            click.echo(f"  {f.name:32s} {_description(f)[:100]}{note}")
    click.echo("run one by its name (`nscli run panda_table`), or copy it here to start your own: `nscli init NAME`")


def _same(a: Path, b: Path) -> bool:
    return a.resolve() == b.resolve()


def _description(f: Path) -> str:
    raw = peek_yaml(f) or {}
    return " ".join(str(raw.get("description", "")).split()) if isinstance(raw, dict) else ""
