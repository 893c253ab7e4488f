"""Options shared by several commands."""

from __future__ import annotations

from pathlib import Path

import click

from .. import _data, registry
from ..errors import ScenarioError, did_you_mean

DEFAULT_OUT = Path("results") / "runs"


def scenario_file(arg: Path) -> Path:
    """A scenario argument as a file: a path as given, or a bare name (``panda_table``) from
    ./scenarios/ or the shipped scenarios (:func:`nscli._data.resolve_scenario`)."""
    path = _data.resolve_scenario(arg)
    if path.is_dir():  # refused here, unopened, with what would be valid (the loader says less)
        raise ScenarioError(str(arg), "", "is a directory, not a scenario file; give a scenario file "
                            "(scenarios/slider_wall.yaml) or the name of one (`nscli list scenarios`)")
    if _data.is_name(arg) and not path.exists():
        mine = sorted(p.stem for p in _data.USER_SCENARIOS.glob("*.yaml")) if _data.USER_SCENARIOS.is_dir() else []
        raise ScenarioError(str(arg), "", "no such file, and no scenario of that name in ./scenarios/ or shipped "
                            f"with nscli; {did_you_mean(str(arg), mine + list(_data.scenario_files()))} "
                            "(`nscli list scenarios`)")
    return path


def resolve_scenarios(ctx, param, value):
    if isinstance(value, tuple):
        return tuple(scenario_file(v) for v in value)
    return scenario_file(value) if value is not None else None


scenario_args = click.argument("scenarios", nargs=-1, required=True, callback=resolve_scenarios,
                               type=click.Path(path_type=Path))
#: one scenario (``nscli compare``)
scenario_arg = click.argument("scenario", callback=resolve_scenarios, type=click.Path(path_type=Path))
out_option = click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=DEFAULT_OUT,
                          show_default=True, help="Root folder of the results: OUT/<scenario>/<method>/.")
duration_option = click.option("--duration", type=click.FloatRange(min=0, min_open=True), default=None,
                               help="Override sim.duration [s].")
def _one_method(ctx, param, value: str | None):
    if value is not None and value not in registry.methods():
        raise click.BadParameter(f"{value!r}: choose from {', '.join(registry.methods())}"
                                 f"{registry.missing_hint(registry.METHOD_GROUP, value)}")
    return value


method_option = click.option("--method", default=None, callback=_one_method, metavar="METHOD",
                             help="Override projector.method (`nscli list methods`, plugins included).")


#: what ``--methods`` runs when not given (:func:`nscli.registry.default_methods`; a test keeps them equal)
DEFAULT_METHODS_HELP = ("continuous, discontinuous, dls, hqp, weighted: every shipped method but tsid, which runs "
                        "only when named (it needs `nscli tsid setup`), as do plugin methods")


def parse_methods(ctx, param, value: str | None):
    """A comma-separated list of methods (default: :func:`nscli.registry.default_methods`)."""
    if value is None:
        return registry.default_methods()
    methods = [m.strip() for m in value.split(",") if m.strip()]
    known = registry.methods()
    bad = [m for m in methods if m not in known]
    if bad or not methods:
        hint = registry.missing_hint(registry.METHOD_GROUP, bad[0]) if bad else ""
        raise click.BadParameter(f"{', '.join(bad) or value!r}: choose from {', '.join(known)}{hint}")
    return methods

allow_coarse_option = click.option(
    "--allow-coarse", is_flag=True, default=False,
    help="Run even when sim.dt is numerically unstable for the scenario's fastest mode (sim.allow_coarse; "
         "the results are flagged in metrics.json under `accuracy`).")


def accuracy_warnings(loaded) -> None:
    """One warning line on stderr per loaded scenario whose time step is not accurate."""
    for sc in loaded:
        acc = getattr(sc, "accuracy", None)
        line = acc.warning() if acc is not None else None
        if line:
            click.echo(f"{sc.file}: {line}", err=True)


def preflight(out: Path, loaded, files: tuple[str, ...] = ()) -> None:
    """Before the first simulation: run folders distinct, the output location writable with room,
    no symbolic link below it where a run folder (or one of ``files``, sub-paths of ``out``) goes."""
    from ..errors import NscliError
    from ..results import estimated_bytes
    from ..writing import check_output

    seen: dict[tuple[str, str], str] = {}
    for sc in loaded:
        key = (sc.name, sc.method)
        if key in seen:
            raise NscliError(f"{sc.file}: name: {sc.name!r} is also the name of {seen[key]}; both runs would be "
                             f"written to {out / sc.name / sc.method} and one would overwrite the other; give one "
                             "of them another `name`")
        seen[key] = sc.file
    check_output(out, sum(estimated_bytes(sc) for sc in loaded),
                 tuple(f"{sc.name}/{sc.method}" for sc in loaded), files=files)


def named_files(**values: str | None) -> dict[str, str | None]:
    """``--rerun FILE`` / ``--mcap FILE`` as the files to write (:func:`nscli.writing.named_file`:
    checked, a link followed); None and "" (no FILE: the default beside metrics.json) unchanged."""
    from ..writing import named_file

    return {k: str(named_file(Path(v), f"--{k}")) if v else v for k, v in values.items()}
