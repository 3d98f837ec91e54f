"""``teachapp info``, ``export``, ``recover``, ``label``, ``trim`` and ``replay``: working with
recordings.

Example::

    teachapp info recordings/pull.mcap
    teachapp label recordings/pull.mcap --success --task "pull the cart" --note "clean take"
    teachapp trim recordings/pull.mcap --out recordings/pull-trimmed.mcap
    teachapp export recordings/pull.mcap --format urscript --out pull.script
    teachapp export recordings/pick.mcap --format program --out pick.program.json
    teachapp export pick.program.json --format urscript --load socket
    teachapp recover recordings/pull.mcap.part
    teachapp replay recordings/pull.mcap --execute --out recordings/pull-replay.mcap

Nothing is ever overwritten unless ``--force`` is given; corrupt or foreign files end with one
line on stderr and exit code 2.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import typer

from teachapp.errors import InvalidInputError

_FORMATS = "json, csv, urscript, program, viser, trajectory or lerobot"


def _fmt_bytes(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000  # type: ignore[assignment]
    return f"{n} B"


def _short(text: str, width: int = 90) -> str:
    text = " ".join(text.split())
    return text if len(text) <= width else text[: width - 1] + "…"


def _print_info(info: Any, max_events: int) -> None:
    echo = typer.echo
    state = "finished" if info.complete else "UNFINISHED (run teachapp recover)"
    echo(f"file       {info.path} ({_fmt_bytes(info.size_bytes)}, {state})")
    echo(
        f"duration   {info.duration_s:.3f} s (control clock {info.start_t_ns / 1e9:.3f} … "
        f"{info.end_t_ns / 1e9:.3f} s), {info.message_count} messages"
    )
    session = info.metadata.get("teachapp.session", {})
    robot = info.metadata.get("teachapp.robot", {})
    echo(f"model      {robot.get('model', '?')}    task: {session.get('task') or '-'}")
    if session.get("note"):
        echo(f"note       {_short(session['note'])}")
    modes = ", ".join(
        f"{m} {info.mode_time_s[m]:.1f} s" if m in info.mode_time_s else m
        for m in info.modes_visited
    )
    echo(f"modes      {modes or '-'}")
    echo("topics")
    width = max((len(t.topic) for t in info.topics), default=10)
    for t in info.topics:
        echo(f"  {t.topic:<{width}}  {t.type:<38} {t.count:>9}  {t.rate_hz:8.1f} Hz")
    standing = {id(w) for w in info.standing_waypoints()}
    echo(f"waypoints  {len(info.waypoints)} ({len(standing)} standing)")
    for w in info.waypoints:
        q = ", ".join(f"{v:+.3f}" for v in w.q_rad)
        x, y, th = (float(v) for v in w.base_pose_world)
        label = f" {w.label!r}" if w.label else ""
        echo(
            f"  {w.index:>3}{label} t={(w.t_ns - info.start_t_ns) / 1e9:.3f} s  q=[{q}] rad  "
            f"base=({x:.3f} m, {y:.3f} m, {th:.3f} rad)"
            + ("" if id(w) in standing else "  (withdrawn)")
        )
    echo(f"events     {len(info.events)}")
    for e in info.events[:max_events]:
        t_s = (e.t_ns - info.start_t_ns) / 1e9
        echo(f"  {t_s:9.3f} s  {e.level.name:<5} {e.kind:<16} {_short(e.text, 70)}")
    if len(info.events) > max_events:
        echo(f"  … {len(info.events) - max_events} more (--max-events N, or --json)")
    echo("metadata")
    for name, values in info.metadata.items():
        for key, value in values.items():
            echo(f"  {name}.{key} = {_short(value, 80)}")
    for note in info.notes:
        echo(f"note: {note}")


def _check_output(path: Path, force: bool) -> None:
    if path.exists() and not force:
        raise InvalidInputError(f"{path} exists; pass --force to overwrite it")


def register(app: typer.Typer) -> None:
    """Add ``info``, ``export``, ``recover``, ``label``, ``trim`` and ``replay`` to ``app``."""

    @app.command("info")
    def info(
        file: Path = typer.Argument(..., help="A recording (.mcap, or a .mcap.part)."),
        as_json: bool = typer.Option(False, "--json", help="Print everything as JSON."),
        max_events: int = typer.Option(40, "--max-events", help="Events listed in text mode."),
    ) -> None:
        """Show what a recording holds: duration, topics, modes, waypoints, events, metadata.

        Fast on long files: reads the summary and index, not every message.

        Example: teachapp info recordings/pull.mcap --json
        """
        from teachapp.recording.info import recording_info
        from teachapp.recording.label import label_path_of, read_label

        result = recording_info(file)
        label = read_label(file)
        if as_json:
            doc = result.to_json_dict()
            doc["label"] = None if label is None else label.model_dump()
            typer.echo(json.dumps(doc, indent=2))
        else:
            _print_info(result, max_events)
            if label is None:
                typer.echo("label      - (teachapp label FILE --success|--failure)")
            else:
                typer.echo(
                    f"label      {label.outcome}  task: {label.task or '-'}  "
                    f"({label_path_of(file).name}, {label.labelled_at_utc})"
                )
                if label.note:
                    typer.echo(f"           note: {_short(label.note)}")

    @app.command("export")
    def export(
        files: list[Path] = typer.Argument(
            ...,
            help="A recording (.mcap) or a program (.program.json); several recordings for "
            "--format lerobot (one episode each).",
        ),
        fmt: str = typer.Option(..., "--format", "-f", help=f"Output format: {_FORMATS}."),
        out: Path | None = typer.Option(
            None,
            "--out",
            "-o",
            help="Output file (default: next to the recording); lerobot: a new folder.",
        ),
        force: bool = typer.Option(
            False, "--force", help="Overwrite an existing output file (never a dataset folder)."
        ),
        speed: float | None = typer.Option(
            None, "--speed", help="urscript/program: speed v of every joint move [rad/s]."
        ),
        acceleration: float | None = typer.Option(
            None,
            "--acceleration",
            help="urscript/program: acceleration a of every joint move [rad/s²].",
        ),
        blend: float | None = typer.Option(
            None, "--blend", help="urscript/program: blend radius r of every joint move [m]."
        ),
        load: str = typer.Option(
            "polyscope",
            "--load",
            help="urscript: 'polyscope' (a Script node: ends with the call NAME()) or 'socket' "
            "(sent to the controller's port 30001/30002: no trailing call).",
        ),
        part_mass: float | None = typer.Option(
            None,
            "--part-mass",
            help="program/urscript of a recording: the part's mass [kg] (default: as declared "
            "in the recording, else 0).",
        ),
        rate: float | None = typer.Option(
            None, "--rate", help="trajectory: resample at this rate [Hz] (default: every tick)."
        ),
        fps: int = typer.Option(50, "--fps", help="lerobot: frames per second (an integer)."),
        repo_id: str | None = typer.Option(
            None, "--repo-id", help="lerobot: the dataset's NAMESPACE/NAME (default local/DIR)."
        ),
        include_failed: bool = typer.Option(
            False, "--include-failed", help="lerobot: keep the episodes labelled failed."
        ),
    ) -> None:
        """Export a recording or a program: waypoints or steps (JSON, CSV), URScript, an
        editable program, a viser scene, the dense trajectory, or several recordings as one
        LeRobot dataset.

        program: the demonstration as an editable, versioned program (NAME.program.json).
        urscript: a runnable .script (def NAME(): … end), joint moves as movej, linear as
        movel, gripper actions as tool outputs. JSON/CSV of a recording: its waypoints with
        their actions; of a program: its steps with motion parameters and actions. A program
        is validated first: an invalid one is refused and nothing is written.
        trajectory: every tick (or --rate HZ) of joints and base; CSV, or parquet for .parquet.
        lerobot: a LeRobot v3.0 dataset folder, one episode per recording (docs/datasets.md).

        Example: teachapp export recordings/pick.mcap --format program --out pick.program.json
        """
        from teachapp.cli.exports import FORMATS, MULTI_FILE_FORMATS, export_recording

        if fmt not in FORMATS:
            raise InvalidInputError(f"unknown --format {fmt!r}; valid: {_FORMATS}")
        if fmt in MULTI_FILE_FORMATS:
            from teachapp.datasets.lerobot import export_lerobot

            if out is None:
                raise InvalidInputError("--format lerobot needs --out DIR (a new folder)")
            report = export_lerobot(
                files,
                out,
                fps=fps,
                repo_id=repo_id,
                include_failed=include_failed,
                progress=lambda s: typer.echo(s, err=True),
            )
            typer.echo(report.summary())
            return
        if len(files) != 1:
            raise InvalidInputError(
                f"--format {fmt} takes one recording, not {len(files)} "
                "(only --format lerobot takes several)"
            )
        if part_mass is not None and not (0.0 <= part_mass <= 50.0):
            raise InvalidInputError(f"--part-mass must be in [0, 50] kg, not {part_mass}")
        target = export_recording(
            files[0],
            fmt,
            out,
            force=force,
            acceleration_rad_s2=acceleration,
            speed_rad_s=speed,
            blend_m=blend,
            rate_hz=rate,
            load=load,
            part_mass_kg=part_mass,
        )
        typer.echo(f"wrote {target}")

    @app.command("recover")
    def recover_cmd(
        file: Path = typer.Argument(
            ..., help="A .mcap.part left by a crash, or a truncated .mcap."
        ),
        out: Path | None = typer.Option(
            None, "--out", "-o", help="Output file (default: NAME.mcap, or NAME.recovered.mcap)."
        ),
        keep_part: bool = typer.Option(False, "--keep-part", help="Keep the .part after recovery."),
        rosbag2: bool = typer.Option(
            False, "--rosbag2", help="Also write a rosbag2 metadata.yaml next to the result."
        ),
    ) -> None:
        """Turn an unfinished or truncated recording into a finished one (every complete record).

        Example: teachapp recover recordings/demo.mcap.part
        """
        from teachapp.recording.recover import recover
        from teachapp.recording.rosbag2 import write_rosbag2_metadata

        if out is not None:
            _check_output(out, False)
        typer.echo(f"recovering {file} …", err=True)
        target = recover(file, out=out, keep_part=keep_part)
        typer.echo(f"wrote {target}")
        if rosbag2:
            typer.echo(f"wrote {write_rosbag2_metadata(target)}")

    @app.command("label")
    def label_cmd(
        file: Path = typer.Argument(..., help="A recording (.mcap)."),
        success: bool = typer.Option(False, "--success", help="The demonstration succeeded."),
        failure: bool = typer.Option(False, "--failure", help="It failed (left out of datasets)."),
        task: str = typer.Option("", "--task", help="The task text (default: the recording's)."),
        note: str = typer.Option("", "--note", help="A note."),
    ) -> None:
        """Mark a demonstration as a success or a failure, with its task text and a note.

        The label is written beside the recording as NAME.label.json (the recording is never
        rewritten); labelling again replaces it. `teachapp info` shows it.

        Example: teachapp label recordings/pull.mcap --failure --note "dropped the part"
        """
        from teachapp.recording.info import recording_info
        from teachapp.recording.label import write_label

        if success == failure:
            raise InvalidInputError("give exactly one of --success and --failure")
        if not recording_info(file).complete:  # a teachapp recording: else one line, exit 2
            raise InvalidInputError(f"{file} is unfinished; run `teachapp recover {file}` first")
        typer.echo(f"wrote {write_label(file, success=success, task=task, note=note)}")

    @app.command("trim")
    def trim_cmd(
        file: Path = typer.Argument(..., help="A recording (.mcap)."),
        out: Path = typer.Option(..., "--out", "-o", help="The trimmed copy (a new file)."),
        start: float | None = typer.Option(
            None, "--start", help="Keep from this time [s from the start] (default: detected)."
        ),
        end: float | None = typer.Option(
            None, "--end", help="Keep up to this time [s from the start] (default: detected)."
        ),
    ) -> None:
        """Write a copy without the idle time at the start and the end (no force on the hand,
        no motion), keeping every waypoint and event; --start/--end set the window by hand.

        Example: teachapp trim recordings/pull.mcap --out recordings/pull-trimmed.mcap
        """
        from teachapp.recording.trim import trim_recording

        typer.echo(f"trimming {file} …", err=True)
        typer.echo(trim_recording(file, out, start_s=start, end_s=end).summary())

    @app.command("replay")
    def replay(
        file: Path = typer.Argument(..., help="A recording (.mcap) with waypoints."),
        execute: bool = typer.Option(
            False,
            "--execute",
            help="Run the recording's program on the simulated robot and record it.",
        ),
        out: Path | None = typer.Option(
            None, "--out", "-o", help="--execute: the new recording (default: NAME-replay.mcap)."
        ),
        force: bool = typer.Option(
            False, "--force", help="--execute: overwrite --out if it exists."
        ),
        speed_scale: float = typer.Option(
            1.0,
            "--speed-scale",
            help="--execute: fraction (0, 1] of the joint and base limits used.",
        ),
        rosbag2: bool = typer.Option(
            False, "--rosbag2", help="--execute: also write a rosbag2 metadata.yaml."
        ),
        host: str = typer.Option(
            "127.0.0.1", "--host", help="Browser replay: address to serve on."
        ),
        port: int = typer.Option(8080, "--port", help="Browser replay: port."),
    ) -> None:
        """Replay a recording in the browser, or (--execute) run its waypoints on the simulator.

        --execute: the recording's program (a joint move per waypoint, its actions) run by the
        executor of `teachapp run`: the base driven to each waypoint's base pose, then the arm,
        within the joint limits; recorded to --out.

        Example: teachapp replay recordings/pull.mcap --execute --out recordings/pull-replay.mcap
        """
        if not execute:
            try:
                from teachapp.webapp.replay import serve_replay
            except ImportError as exc:
                raise InvalidInputError(
                    f"the browser replay is not available in this installation ({exc}); "
                    "use --execute to run the waypoints on the simulator"
                ) from None
            from teachapp.cli.handshake_noise import quiet_websocket_noise

            quiet_websocket_noise()
            serve_replay(file, host=host, port=port)
            return
        from teachapp.program.execute import execute_recording
        from teachapp.recording.paths import safe_recording_path
        from teachapp.recording.rosbag2 import write_rosbag2_metadata

        replace: Path | None = None
        if out is not None and out.exists():
            _check_output(out, force)
            # --force: record beside it first; the old file goes only once the new one exists
            replace, out = out, safe_recording_path(out.parent, out.name + ".new")
        report = execute_recording(
            file, out=out, speed_scale=speed_scale, progress=lambda s: typer.echo(s, err=True)
        )
        if replace is not None and report.recording is not None:
            os.replace(report.recording, replace)
            report.recording = replace
        typer.echo(report.summary())
        if rosbag2 and report.recording is not None:
            typer.echo(f"wrote {write_rosbag2_metadata(report.recording)}")
