"""The ``robustvt`` command line.

Every error a user can cause ends in one line on stderr naming the field and
the problem, and exit code 2; no traceback.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Annotated

import typer

from . import __version__

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Design and robustness analysis of visual tracking controllers (Tsai and Song).",
)

DEFAULT_OUT = Path("robustvt-results")


class UserError(Exception):
    """A problem with what the user asked for: reported in one line, exit code 2."""


#: What Ctrl-C leaves and how to go on, set by the running command.
_INTERRUPT = {"hint": "results already written are whole"}


def _locked(out):
    """The lock of an output folder for the life of the command (or nothing without one)."""
    import contextlib

    from .io import folder_lock

    return contextlib.nullcontext() if out is None else folder_lock(out)


def _parse_params(items: list[str]) -> tuple[dict, dict]:
    """Split NAME=VALUE overrides between Nominal and Quantizer fields."""
    from .parameters import Nominal, Quantizer

    nominal, quantizer = {}, {}
    names = {f.name: nominal for f in dataclasses.fields(Nominal)}
    names |= {f.name: quantizer for f in dataclasses.fields(Quantizer) if f.name != "law"}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or name not in names:
            known = ", ".join(sorted(names))
            raise UserError(f"--param: expected NAME=VALUE with NAME one of {known}; got {item!r}")
        if name == "mode":
            value = text
        else:
            try:
                parts = [float(p) for p in text.split(",")]
            except ValueError:
                raise UserError(f"{name}: not a number: {text!r}") from None
            pairs = name in ("image", "tilt_range")
            if len(parts) != (2 if pairs else 1):
                raise UserError(
                    f"{name}: expected {'LO,HI' if pairs else 'one number'}, got {text!r}"
                )
            value = tuple(parts) if pairs else parts[0]
        names[name][name] = value
    return nominal, quantizer


@app.command()
def reproduce(
    experiment: Annotated[str, typer.Argument(help="exp1, exp2 or all.")] = "all",
    out: Annotated[Path, typer.Option(help="Folder for figures and summary.json.")] = (
        DEFAULT_OUT / "reproduce"
    ),
    param: Annotated[
        list[str] | None,
        typer.Option(
            help="Override a Table I value or quantizer setting, NAME=VALUE "
            "(fx, fy, W, dy, D, T, image, wheel_step, tilt_step, mode, wheel_max, "
            "tilt_range). Repeatable."
        ),
    ] = None,
):
    """Reproduce the paper's experiments (Figs. 6-9) against the truth plant."""
    from .experiments import EXPERIMENTS
    from .parameters import Quantizer

    chosen = ["exp1", "exp2"] if experiment == "all" else [experiment]
    if any(name not in EXPERIMENTS for name in chosen):
        raise UserError(f"experiment: unknown {experiment!r} (expected exp1, exp2 or all)")
    nominal_changes, quantizer_changes = _parse_params(param or [])
    settings = {}
    for name in chosen:
        base = EXPERIMENTS[name]
        settings[name] = dataclasses.replace(
            base,
            nominal=base.nominal.replace(**nominal_changes),
            quantizer=Quantizer(**{**dataclasses.asdict(base.quantizer), **quantizer_changes}),
        )
    _INTERRUPT["hint"] = "the figures written are whole; run the command again for the rest"
    with _locked(out):
        _reproduce(settings, out)


def _reproduce(settings, out):
    from .experiments import exp1, exp2, run_summary
    from .io import provenance, write_json
    from .plots import plot_errors_and_commands, plot_tracking, save

    summary, figures = {}, []
    if "exp1" in settings:
        runs = exp1(settings["exp1"])
        summary["exp1"] = {k: run_summary(r) for k, r in runs.items()}
        for key, fig_no in (("without_law", 6), ("with_law", 7)):
            title = f"Exp 1 {key.replace('_', ' ')} (17), small gains (paper Fig. {fig_no})"
            fig = plot_errors_and_commands(runs[key], title, theory=runs["theory"])
            figures.append(save(fig, out / f"exp1_{key}.png"))
    if "exp2" in settings:
        runs = exp2(settings["exp2"])
        summary["exp2"] = {}
        for key, fig_no in (("small_gains", 8), ("large_gains", 9)):
            entry = run_summary(runs[key])
            entry["unquantized"] = run_summary(runs[f"{key}_unquantized"])
            summary["exp2"][key] = entry
            title = f"Exp 2 {key.replace('_', ' ')}, law (17) (paper Fig. {fig_no})"
            fig = plot_tracking(runs[key], title, unquantized=runs[f"{key}_unquantized"])
            figures.append(save(fig, out / f"exp2_{key}.png"))
    summary["provenance"] = provenance(
        settings={
            k: {
                "duration": s.duration,
                "target_start": s.target_start,
                "width": s.width,
                "velocity_rel": s.velocity_rel,
                "nominal": s.nominal.asdict(),
                "quantizer": dataclasses.asdict(s.quantizer),
            }
            for k, s in settings.items()
        }
    )
    path = write_json(out / "summary.json", summary)
    for name, runs_ in summary.items():
        if name == "provenance":
            continue
        for key, entry in runs_.items():
            final = ", ".join(f"{x:.2f}" if x is not None else "nan" for x in entry["final_error"])
            band = ", ".join(f"{x:.2f}" if x is not None else "nan" for x in entry["band"])
            typer.echo(
                f"{name} {key:12s} final error ({final}) px, band ({band}) px, "
                f"converged {entry['converged']}, lost {entry['lost']}"
            )
    typer.echo(f"figures: {', '.join(str(f) for f in figures)}")
    typer.echo(f"summary: {path}")


def _gains(text: str | None):
    """--gains: a named set or three comma-separated numbers."""
    if text is None:
        return None
    if text in ("paper_small", "paper_large"):
        return text
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise UserError(f"--gains: expected A1,A2,A3 or a named set, got {text!r}") from None
    if len(values) != 3:
        raise UserError(f"--gains: expected three values, got {len(values)}")
    if not all(0 < a <= 1e4 for a in values):  # NaN fails too; 1e4 1/s: see studies.Gain
        raise UserError(f"--gains: each gain must be in (0, 1e4] 1/s, got {text!r}")
    return values


def _progress(label: str):
    from tqdm import tqdm

    return tqdm(total=0, desc=label, unit="", file=sys.stderr, disable=None, leave=False)


@app.command()
def cm(
    study: Annotated[Path, typer.Argument(help="Study file (TOML).")],
    gains: Annotated[str | None, typer.Option(help="A1,A2,A3 or a named set.")] = None,
    samples: Annotated[int | None, typer.Option(help="I.i.d. samples (default: study).")] = None,
    seed: Annotated[int | None, typer.Option(help="Seed (default: study).")] = None,
    eps: Annotated[float | None, typer.Option(help="Certificate eps.")] = None,
    beta: Annotated[float | None, typer.Option(help="Certificate beta.")] = None,
    json_: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    out: Annotated[Path | None, typer.Option(help="Write cm.json and cm.png here.")] = None,
):
    """Robustness constants C_M, C_M^sym and C_N of a study, with certificate and worst case."""
    import json

    from .io import check_finite, provenance
    from .report import write_cm
    from .robustness import analyse
    from .studies import load_study

    asked = {"samples": samples, "eps": eps, "beta": beta}
    asked = {k: v for k, v in asked.items() if v is not None}
    # the options pass the study's checks too (ranges, memory), so --samples is named
    spec = load_study(study, **({"analysis": asked} if asked else {}))
    _INTERRUPT["hint"] = "nothing partial is written; run the command again"
    with _locked(out), _progress("cm") as bar:
        report, values = analyse(
            spec,
            alpha=_gains(gains),
            samples=samples,
            seed=seed,
            eps=eps,
            beta=beta,
            progress=bar,
        )
        report["provenance"] = provenance(study_text=spec.text)
        check_finite(report)  # an overflow fails here, by name, before any output
        if out is not None:
            write_cm(report, values, out)
    if json_:
        typer.echo(json.dumps(report))
        return
    v = report["verdict"]
    typer.echo(f"study {report['study']}, gains {report['gains']}, {report['samples']} samples")
    typer.echo(
        f"  C_M      {report['C_M']:.6g}  (sampled {report['C_M_sampled']:.6g}, "
        f"refinement +{100 * (report['refinement_gain'] or 0):.1f}%)"
    )
    typer.echo(f"  C_M^sym  {report['C_M_sym']:.6g}  (sampled {report['C_M_sym_sampled']:.6g})")
    typer.echo(f"  C_N      {report['C_N']:.6g}  (sampled {report['C_N_sampled']:.6g})")
    evt = report["evt_estimate"].get("estimate")
    typer.echo(f"  extreme-value estimate {'none' if evt is None else f'{evt:.6g}'} (not a bound)")
    typer.echo(f"  certificate: {report['certificate']['statement']}")
    typer.echo(f"  verdict: {v['statement']}")
    if out is not None:
        typer.echo(f"written: {out / 'cm.json'}, {out / 'cm.png'}")


@app.command()
def gains(
    study: Annotated[Path, typer.Argument(help="Study file (TOML).")],
    objective: Annotated[
        str | None, typer.Option(help="min-gain, max-decay, min-bound or paper.")
    ] = None,
    form: Annotated[str | None, typer.Option(help="lp (exact directions) or lmi.")] = None,
    condition: Annotated[str | None, typer.Option(help="theorem1 or decay.")] = None,
    eta: Annotated[float | None, typer.Option(help="Required decay rate (min-gain), 1/s.")] = None,
    pareto_front: Annotated[
        bool, typer.Option("--pareto/--no-pareto", help="Also compute the Pareto front.")
    ] = True,
    json_: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    out: Annotated[
        Path | None, typer.Option(help="Write gains.json, pareto.csv, pareto.png here.")
    ] = None,
):
    """Design gains by convex optimisation (cvxpy, Clarabel), certified and checked."""
    import json

    from .io import check_finite, provenance
    from .report import write_design
    from .studies import load_study
    from .synthesis import Infeasible, design, pareto_of

    overrides = {} if eta is None else {"design": {"eta": eta}}
    spec = load_study(study, **overrides)
    _INTERRUPT["hint"] = "nothing partial is written; run the command again"
    with _locked(out), _progress("gains") as bar:
        try:
            result = design(
                spec,
                objective=objective,
                form=form,
                condition=condition,
                progress=lambda text: bar.set_postfix_str(text),
            )
        except Infeasible as exc:
            print(f"robustvt: infeasible: {exc}", file=sys.stderr)
            raise typer.Exit(1) from None
        report = result.report
        front = pareto_of(spec, result) if pareto_front else None
        if front is not None:
            report["pareto"] = front
        report["provenance"] = provenance(study_text=spec.text)
        check_finite(report)  # an overflow fails here, by name, before any output
        if out is not None:
            write_design(spec, report, out)
    if json_:
        typer.echo(json.dumps(report))
        return
    typer.echo(f"study {spec.name}: objective {report['objective']}")
    typer.echo(f"  gains    {', '.join(f'{a:.5g}' for a in report['gains'])} (1/s)")
    if report["objective"] == "paper":
        typer.echo(f"  {report['statement']}")
    else:
        typer.echo(f"  eta      {report['eta']:.5g} 1/s ({report['form']}, {report['condition']})")
        typer.echo(f"  bound    C_N / eta = {report['ultimate_bound']:.5g} px")
        typer.echo(
            f"  solver   {report['solver']} {report['status']}, "
            f"{report['solve_time_s']:.2f} s, {report['rounds']} rounds, working set "
            f"{report['working_set']}, {report['adversarial_added']} added by search"
        )
    typer.echo(f"  certificate: {report['certificate']['statement']}")
    c = report["check"]
    typer.echo(
        f"  check (seed {c['seed']}): C_M = {c['C_M']:.5g}, margin alpha_min / C_M = "
        f"{c['margin']:.4g}, alpha_min > C_M: {c['alpha_min_above_C_M']}"
    )
    if "pareto" in report:
        for name, row in report["pareto"]["paper"].items():
            typer.echo(f"  {name}: guaranteed decay rate {row['eta']:.4g} 1/s on the samples")
    if out is not None:
        typer.echo(f"written: {out / 'gains.json'}")


@app.command()
def sweep(
    study: Annotated[Path, typer.Argument(help="Study file (TOML) with a [sweep] section.")],
    trials: Annotated[int | None, typer.Option(help="Trials per cell (default: study).")] = None,
    chunk: Annotated[int | None, typer.Option(help="Trials per chunk (default: study).")] = None,
    workers: Annotated[int | None, typer.Option(help="Run on a local Dask cluster.")] = None,
    scheduler: Annotated[str | None, typer.Option(help="Address of a Dask scheduler.")] = None,
    resume: Annotated[bool, typer.Option(help="Continue the sweep in --out.")] = False,
    out: Annotated[Path | None, typer.Option(help="Result folder.")] = None,
    json_: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
):
    """Monte-Carlo validation sweep against the truth plant, in process or on Dask."""
    import json

    from .montecarlo import run_sweep
    from .studies import load_study

    if workers is not None and scheduler is not None:
        raise UserError("--workers and --scheduler: give one of them")
    if workers is not None and workers < 1:
        raise UserError(f"--workers: must be >= 1, got {workers}")
    spec = load_study(study)
    out = out or DEFAULT_OUT / "sweep" / spec.folder_name
    _INTERRUPT["hint"] = (
        f"the chunks written in {out / 'chunks'} are whole; the same command with --resume "
        "finishes the sweep"
    )
    with _progress("sweep") as bar:
        summary = run_sweep(
            spec,
            out,
            trials=trials,
            chunk=chunk,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            progress=bar,
        )
    if json_:
        typer.echo(json.dumps(summary))
    else:
        typer.echo(f"sweep {spec.name}: {len(summary['cells'])} cells")
        for row in summary["cells"]:
            p = row["prediction"]
            values = ", ".join(f"{k}={v}" for k, v in row["values"].items())
            typer.echo(
                f"  {values}: success {row['successes']}/{row['trials']} "
                f"[{row['ci_low']:.3f}, {row['ci_high']:.3f}], certified {p['certified']} "
                f"(margin {p['margin']:.3g}); {row['agreement']}"
            )
        typer.echo(f"results: {out}")
    if summary["failures"]:
        for f in summary["failures"]:
            print(
                f"robustvt: chunk failed: cell {f['cell']} {f['values']}, trials from "
                f"{f['first_trial']}, seed {f['seed_entropy']} key {f['spawn_key']}: "
                f"{f['error']}",
                file=sys.stderr,
            )
        raise typer.Exit(1)


def default_study() -> Path:
    """studies/theorem1.toml: in the working folder, the source tree, or the installed copy."""
    here = Path(__file__).parent
    for folder in (Path("studies"), here.parent / "studies", here / "_studies"):
        if (folder / "theorem1.toml").exists():
            return folder / "theorem1.toml"
    raise UserError("study: no study named and studies/theorem1.toml is nowhere to be found")


@app.command()
def run(
    study: Annotated[
        Path | None, typer.Argument(help="Study file (TOML); default studies/theorem1.toml.")
    ] = None,
    out: Annotated[Path | None, typer.Option(help="Result folder.")] = None,
):
    """One study end to end: C_M and C_N, gain design, Monte-Carlo validation, report.

    Run again into the same folder, it finishes an interrupted sweep and
    rewrites the report; a folder of another study is refused.
    """
    from .report import run_study
    from .studies import load_study

    spec = load_study(study or default_study())
    out = out or DEFAULT_OUT / "run" / spec.folder_name
    _INTERRUPT["hint"] = (
        f"the files written in {out} are whole; the same command again finishes the study "
        "(its sweep resumes)"
    )
    with _progress("run") as bar:
        report = run_study(spec, out, progress=bar.set_description_str)
    v = report["cm"]["verdict"]
    typer.echo(f"study {spec.name}: {v['statement']}")
    if report["designed_gains"] is not None:
        g = report["gains"]
        typer.echo(
            f"designed gains {', '.join(f'{a:.4g}' for a in g['gains'])} 1/s "
            f"(check: margin {g['check']['margin']:.3g})"
        )
    for finding in report["findings"]:
        typer.echo(f"- {finding}")
    typer.echo(f"report: {out / 'report.html'} (and report.md, report.json)")


@app.command()
def version():
    """Print the version of robustvt."""
    typer.echo(__version__)


def main(argv=None) -> int:
    """Entry point: run the app, turn user errors into one line and exit code 2."""
    try:
        code = app(args=argv, prog_name="robustvt", standalone_mode=False)
    except (UserError, ValueError) as exc:
        print(f"robustvt: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a folder or file that cannot be written or read
        where = exc.filename or "output"  # a full disk may name no file
        print(f"robustvt: error: {where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"robustvt: interrupted; {_INTERRUPT['hint']}", file=sys.stderr)
        return 130
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        print("robustvt: aborted", file=sys.stderr)
        return 130
    except typer.TyperException as exc:  # usage errors: unknown option, bad value
        if type(exc).__name__ == "NoArgsIsHelpError":
            app(args=["--help"], prog_name="robustvt", standalone_mode=False)
            return 0
        print(f"robustvt: error: {exc.format_message()}", file=sys.stderr)
        return 2
    if code == 130:  # typer turns Ctrl-C into a silent exit code 130; no command returns it
        print(f"robustvt: interrupted; {_INTERRUPT['hint']}", file=sys.stderr)
    return code if isinstance(code, int) else 0


def entry():
    """Console-script entry point."""
    sys.exit(main())
