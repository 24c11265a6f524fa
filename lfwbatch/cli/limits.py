"""``lfwbatch limits``: build, extend, show, correct and rebuild residual-limit databases."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from lfwbatch.cli import common
from lfwbatch.cli.help import ManCommand, ManGroup
from lfwbatch.cli.output import print_table
from lfwbatch.cli.progress import weld_progress
from lfwbatch.errors import LimitsError

app = typer.Typer(
    help=(
        "Residual-limit databases: forward/reverse adaptive envelopes per component, learnt "
        "from fault-free welds.\n\nExample: lfwbatch limits build archive/welds --out limits-db"
    ),
    no_args_is_help=True,
    rich_markup_mode=None,
    cls=ManGroup,
)

ArchiveArg = common.WeldsArg
DbArg = Annotated[Path, typer.Argument(help="Limits database folder.", metavar="DB")]
ComponentOpt = Annotated[
    str | None,
    typer.Option("--component", "-c", help="Only welds of this component.", metavar="NAME"),
]
ExcludeOpt = Annotated[
    list[str] | None,
    typer.Option("--exclude", help="Leave this weld out (repeatable).", metavar="WELD_ID"),
]
IncludeOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--include",
        help="Accept this weld whatever screening says (repeatable).",
        metavar="WELD_ID",
    ),
]
HoldOpt = Annotated[
    float | None,
    typer.Option("--hold", help="Envelope peak-hold time [s] (new databases).", metavar="SECONDS"),
]
DecayOpt = Annotated[
    float | None,
    typer.Option("--decay", help="Envelope decay time constant [s].", metavar="SECONDS"),
]
MarginOpt = Annotated[
    float | None,
    typer.Option("--margin", help="Limit = margin × envelope [1].", metavar="FACTOR"),
]
WaitOpt = Annotated[
    float,
    typer.Option(
        "--wait",
        help="How long to wait for another writer of the database [s] (then exit 75).",
        metavar="SECONDS",
    ),
]
MinWeldsOpt = Annotated[
    int | None,
    typer.Option("--min-welds", help="Accepted welds a component needs (8).", metavar="N"),
]


def _settings(
    hold: float | None, decay: float | None, margin: float | None, min_welds: int | None
) -> Any:
    """The ``LimitSettings`` given on the command line (None: the database's or defaults)."""
    from lfwbatch.limits import LimitSettings

    given = {
        k: v
        for k, v in (
            ("hold_s", hold),
            ("decay_s", decay),
            ("margin", margin),
            ("min_welds", min_welds),
        )
        if v is not None
    }

    return LimitSettings(**given) if given else None


def _report(result: Any, json_out: bool) -> None:
    """Print a ``BuildResult``: a table per component, screened-out welds, unused inputs."""
    records = [
        {
            "component": r.component,
            "welds": r.n_welds,
            "added": r.added,
            "already_present": r.already_present,
            "screened_out": [{"weld_id": w, "reason": why} for w, why in r.screened_out],
            "excluded": r.excluded,
            "written": r.written,
            "reason": "",
        }
        for r in result.reports
    ]
    records += [
        {"component": c, "welds": 0, "added": [], "already_present": [], "screened_out": [],
         "excluded": [], "written": False, "reason": why}
        for c, why in result.failed.items()
    ]  # fmt: skip
    records.sort(key=lambda r: r["component"])
    from lfwbatch.batch.loop import input_counts

    failed = result.simulation.filter(
        result.simulation["status"].is_in(["unreadable", "failed", "duplicate", "skipped"])
    ).select("source", "status", "reason")
    code = common.batch_exit_code(result.simulation["status"], ("failed",), ("unreadable",))
    if result.failed and code == 0:
        code = 2  # a component could not be built from these inputs
    if json_out:
        doc = {
            "components": records,
            "not_used": failed.to_dicts(),
            "inputs": input_counts(result.simulation.to_dicts()),
            "unmatched": result.unmatched,
        }
        sys.stdout.write(json.dumps(doc) + "\n")
        raise typer.Exit(code)  # --json never changes the exit code
    print_table(
        ("component", "welds", "added", "already in", "screened out", "excluded"),
        (
            (r["component"], "not built" if r["reason"] else str(r["welds"]), str(len(r["added"])),
             str(len(r["already_present"])), str(len(r["screened_out"])),
             str(len(r["excluded"])))
            for r in records
        ),
    )  # fmt: skip
    for r in records:
        for s in r["screened_out"]:
            common.out.print(
                f"screened out {s['weld_id']}: {s['reason']}", highlight=False, markup=False
            )
    for row in failed.iter_rows(named=True):
        common.err.print(
            f"[yellow]{row['status']}:[/] {escape(row['source'])}: {escape(row['reason'])}"
        )
    for c, why in result.failed.items():
        common.err.print(f"[bold red]not built:[/] {escape(c)}: {escape(why)}")
    for weld_id in result.unmatched:
        common.err.print(
            f"[yellow]no such weld:[/] {escape(weld_id)} (--exclude/--include) matches no weld "
            "of these inputs or the database; check the id"
        )
    raise typer.Exit(code)  # nothing is dropped silently: an unusable input is exit code 2


def _build(
    archive: list[Path], db: Path, rebuild: bool, component: str | None,
    exclude: list[str] | None, include: list[str] | None, settings: Any,
    machine: Path | None, channels: Path | None, meta: list[str] | None, repair: bool,
    repair_max_gap: float, resample: float | None, jobs: int, backend: str,
    scheduler: str | None, json_out: bool, lock_wait: float,
) -> None:  # fmt: skip
    from lfwbatch.batch.limits import build_from_archive
    from lfwbatch.io.recording import find_weld_files

    files = find_weld_files(archive)
    options = common.simulate_options(machine, channels, meta, repair, repair_max_gap, resample)
    with weld_progress(len(files), "limits") as advance:
        result = build_from_archive(
            files, db, options, settings=settings, component=component,
            exclude=exclude or (), include=include or (), rebuild=rebuild,
            jobs=jobs, backend=backend, scheduler=scheduler, on_row=advance,
            lock_wait_s=lock_wait,
        )  # fmt: skip
    _report(result, json_out)


@app.command("build", cls=ManCommand)
def build(
    archive: ArchiveArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="Limits database folder.", metavar="DB")],
    component: ComponentOpt = None,
    exclude: ExcludeOpt = None,
    include: IncludeOpt = None,
    hold: HoldOpt = None,
    decay: DecayOpt = None,
    margin: MarginOpt = None,
    min_welds: MinWeldsOpt = None,
    jobs: common.JobsOpt = 1,
    machine: common.MachineOpt = None,
    channels: common.ChannelsOpt = None,
    meta: common.MetaOpt = None,
    repair: common.RepairOpt = False,
    repair_max_gap: common.RepairGapOpt = 0.02,
    resample: common.ResampleOpt = None,
    backend: common.BackendOpt = "loky",
    scheduler: common.SchedulerOpt = None,
    json_out: common.JsonOpt = False,
    lock_wait: WaitOpt = 0.0,
) -> None:
    """Build or extend a limits database from fault-free welds.

    Welds whose residuals stand out from the others are screened out with the reason; welds
    already in the database are not counted twice; old welds are not recomputed. The
    database is locked while it is written. A component with too few welds is not built,
    with the reason; the others are. Exit code 1 when a simulation failed, else 2 when an
    input was unusable or a component could not be built, 75 when another writer holds the
    database, else 0.

    Example: lfwbatch limits build archive/welds --out limits-db --component blisk-a
    """
    _build(
        archive, out, False, component, exclude, include,
        _settings(hold, decay, margin, min_welds), machine, channels, meta, repair,
        repair_max_gap, resample, jobs, backend, scheduler, json_out, lock_wait,
    )  # fmt: skip


@app.command("rebuild", cls=ManCommand)
def rebuild(
    db: DbArg,
    archive: ArchiveArg,
    component: ComponentOpt = None,
    exclude: ExcludeOpt = None,
    include: IncludeOpt = None,
    hold: HoldOpt = None,
    decay: DecayOpt = None,
    margin: MarginOpt = None,
    min_welds: MinWeldsOpt = None,
    jobs: common.JobsOpt = 1,
    machine: common.MachineOpt = None,
    channels: common.ChannelsOpt = None,
    meta: common.MetaOpt = None,
    repair: common.RepairOpt = False,
    repair_max_gap: common.RepairGapOpt = 0.02,
    resample: common.ResampleOpt = None,
    backend: common.BackendOpt = "loky",
    scheduler: common.SchedulerOpt = None,
    json_out: common.JsonOpt = False,
    lock_wait: WaitOpt = 0.0,
) -> None:
    """Recompute a database from an archive after a model, sheet or settings change.

    Keeps the engineers' exclusions and inclusions. Exit codes as for build.

    Example: lfwbatch limits rebuild limits-db archive/welds --machine calibrated.toml
    """
    _build(
        archive, db, True, component, exclude, include,
        _settings(hold, decay, margin, min_welds), machine, channels, meta, repair,
        repair_max_gap, resample, jobs, backend, scheduler, json_out, lock_wait,
    )  # fmt: skip


@app.command("show", cls=ManCommand)
def show(
    db: DbArg,
    json_out: common.JsonOpt = False,
) -> None:
    """Print what a limits database holds.

    Its components, the machines their limits were learnt from ("unknown": a weld or an
    older database did not say, any machine is accepted), settings and sample rate, and
    every weld it knows per component (accepted, screened out with the reason, excluded or
    removed by the user).

    Example: lfwbatch limits show limits-db --json
    """
    from lfwbatch.limits import open_limits

    info = open_limits(db).describe()
    if json_out:
        sys.stdout.write(json.dumps(info) + "\n")
        return
    print_table(
        ("component", "machines", "welds", "screened out", "rate [Hz]", "hold [s]", "margin [1]",
         "updated"),
        (
            (name, ", ".join(c["machines"] or ["unknown"]), str(c["welds"]),
             str(len(c["screened_out"])), f"{c['sample_rate_hz']:g}",
             str(c["settings"]["hold_s"]), str(c["settings"]["margin"]), c["updated_at"])
            for name, c in info["components"].items()
        ),
        title=str(db),
    )  # fmt: skip
    for name, c in info["components"].items():
        print_table(
            ("weld", "added", "state", "reason"),
            (
                (w["weld_id"], w["date"] or "", w["state"].replace("_", " "), w["reason"] or "")
                for w in c["weld_list"]
            ),
            title=f"welds of {name}",
        )


@app.command("remove", cls=ManCommand)
def remove(
    db: DbArg,
    weld_ids: Annotated[
        list[str], typer.Argument(help="Weld ids to take out.", metavar="WELD_ID...")
    ],
    component: Annotated[
        str | None,
        typer.Option(
            "--component", "-c", help="Their component (default: found in DB).", metavar="NAME"
        ),
    ] = None,
    lock_wait: WaitOpt = 0.0,
) -> None:
    """Take welds out of a component's limits and recompute them.

    For a fault that screening missed: the weld's residuals no longer widen the limits. An
    id the database does not hold is an error (exit 2) and nothing is removed.

    Example: lfwbatch limits remove limits-db LF60-1-20261201-48213907
    """
    from lfwbatch.limits import open_limits, remove_welds

    database = open_limits(db)
    if component is None:
        holders: dict[str, set[str]] = {}
        for c in database.components:
            for w in database.weld_states(c):
                if w["weld_id"] in weld_ids:
                    holders.setdefault(w["weld_id"], set()).add(c)
        missing = [w for w in weld_ids if w not in holders]
        if missing:
            raise LimitsError(
                f"weld(s) {', '.join(missing)} are not in the limits database {db} (no "
                f"component holds them; `lfwbatch limits show {db}` lists its welds); nothing "
                "was removed"
            )
        found = set().union(*holders.values())
        if len(found) != 1:
            raise LimitsError(
                f"cannot tell the component of {', '.join(weld_ids)} in {db} (found in: "
                f"{', '.join(sorted(found))}); give --component"
            )
        component = found.pop()
    removed = remove_welds(db, component, weld_ids, lock_wait_s=lock_wait)
    common.out.print(f"removed {len(removed)} weld(s) from {component}: {', '.join(removed)}")
    entry = open_limits(db).entry(component)
    need = entry["settings"].get("min_welds", 0)
    if len(entry["welds"]) < need:
        common.err.print(
            f"[yellow]warning:[/] {escape(component)} now has {len(entry['welds'])} accepted "
            f"welds, {need} are needed: its welds cannot be diagnosed until fault-free welds "
            f"are added (`lfwbatch limits build ARCHIVE --out {escape(str(db))} --component "
            f"{escape(component)}`)",
            highlight=False,
        )
