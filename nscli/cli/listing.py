"""``nscli list``: robots, scenarios, methods, task kinds."""

from __future__ import annotations

from pathlib import Path

import click

from .. import registry
from ..errors import NscliError
from ..loading import peek_yaml
from ..robot import RobotModel, available_robots, load_robot_spec


@click.command("list")
@click.argument("what", type=click.Choice(["robots", "scenarios", "methods", "tasks"]))
@click.option("--dir", "folder", type=click.Path(file_okay=False, path_type=Path), default=Path("scenarios"),
              show_default=True, help="Folder of scenario files (for `list scenarios`).")
def list_cmd(what: str, folder: Path) -> None:
    """List robots (with joints and frames), scenarios, methods or task kinds (plugins included).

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
        for p in registry.problems():
            if p.group == group:
                click.echo(f"left out: {p.origin}: {p.message}")
    elif what == "robots":
        for name, path in available_robots().items():
            try:
                rm = RobotModel(load_robot_spec(path))
            except NscliError as exc:
                click.echo(f"{name}: cannot load ({exc})")
                continue
            click.echo(f"{name}  ({rm.spec.description})")
            click.echo(f"  file:    {path.name} -> {rm.spec.urdf.name}")
            click.echo(f"  joints:  {', '.join(rm.joint_names)}")
            click.echo(f"  frames:  {', '.join(rm.user_frames()[:12])}")
            if rm.bodies:
                links = {}
                for b in rm.bodies:
                    links.setdefault(b.link, []).append(b.shape.kind.replace("capsule", "capsule/sphere"))
                shown = ", ".join(f"{ln} ({len(v)})" for ln, v in links.items())
                click.echo(f"  collision bodies: {len(rm.bodies)} on {shown}")
                click.echo(f"  self-collision pairs disabled by the SRDF: {len(rm.disabled_pairs)}")
    else:
        if not folder.is_dir():
            raise click.ClickException(f"no folder {folder} here (run it in a checkout of nscli, or give --dir)")
        files = sorted(folder.glob("*.yaml"))
        if not files:
            raise click.ClickException(f"no scenario files (*.yaml) in {folder}")
        for f in files:
            raw = peek_yaml(f) or {}
            desc = " ".join(str(raw.get("description", "")).split()) if isinstance(raw, dict) else ""
            click.echo(f"{f.name:32s} {desc[:100]}")
