"""Hostile cases against ``sliding-star`` and the Python API: run them all and print a table by
class (cases, behaved as documented, slowest). See docs/reliability.md for the promises.

In-process cases come from :mod:`benchmarks.hostile_cases`; the classes ``streams``,
``viewer``, ``signals`` and ``concurrency`` need processes of their own and are run here::

    python -m benchmarks.hostile            # everything (a few minutes on 2 cores)
    python -m benchmarks.hostile --quick    # in-process cases only (seconds)
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import csv
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

from benchmarks.hostile_cases import BASE_TOML, Outcome, api_cases, cli_cases, run_api_case, run_cli_case

EXE = [sys.executable, "-m", "sliding_star.scenarios"]
RUN_FILES = {"figure.png", "metrics.json", "run.rrd", "scenario.toml"}
#: A run of about 2 s of wall time (recorded), to be interrupted or raced.
SLOW_TOML = BASE_TOML.replace("duration = 0.05", "duration = 2.0").replace("record = false", "record = true")


def _env(**extra: str) -> dict[str, str]:
    return {**os.environ, "OPENBLAS_NUM_THREADS": "1", **extra}


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def _judge(klass: str, name: str, t0: float, problems: list[str], detail: str = "") -> Outcome:
    return Outcome(klass, name, not problems, time.perf_counter() - t0, "; ".join(problems) + detail)


def _one_error(proc: subprocess.CompletedProcess, code: int) -> list[str]:
    err = proc.stderr if isinstance(proc.stderr, str) else proc.stderr.decode(errors="replace")
    problems = [] if proc.returncode == code else [f"exit {proc.returncode}, expected {code}"]
    if "Traceback" in err:
        problems.append("traceback")
    if code and len(_lines(err)) != 1:
        problems.append(f"{len(_lines(err))} lines on stderr: {err[-300:]!r}")
    return problems


def stream_cases(tmp: Path) -> list[Outcome]:
    """Closed and full output streams, an ASCII terminal, a full file system."""
    scn = tmp / "s.toml"
    scn.write_text(SLOW_TOML.replace("duration = 2.0", "duration = 0.1"))
    out: list[Outcome] = []
    for cmd in (["list"], ["run", str(scn), "--out", str(tmp / "pipe")]):
        t0 = time.perf_counter()
        p = subprocess.Popen(EXE + cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(), cwd=tmp)
        p.stdout.close()  # the reader is gone before anything is written
        err = p.stderr.read().decode()
        p.wait()
        problems = _one_error(subprocess.CompletedProcess(cmd, p.returncode, "", err), 3)
        out.append(_judge("streams", f"closed stdout: {cmd[0]}", t0, problems))
    for cmd in (["list"], ["run", str(scn), "--out", str(tmp / "closed")]):
        t0 = time.perf_counter()  # started with stdout closed (>&-): no stream at all
        proc = subprocess.run(EXE + cmd, stdout=None, stderr=subprocess.PIPE, text=True, env=_env(), cwd=tmp,
                              preexec_fn=lambda: os.close(1))
        problems = _one_error(proc, 3) + (["wrote the run folder"] if (tmp / "closed").exists() else [])
        out.append(_judge("streams", f"stdout closed (>&-): {cmd[0]}", t0, problems))
    for cmd in (["list"], ["run", str(scn), "--out", str(tmp / "full")]):
        t0 = time.perf_counter()
        with open("/dev/full", "w") as full:
            proc = subprocess.run(EXE + cmd, stdout=full, stderr=subprocess.PIPE, text=True, env=_env(), cwd=tmp)
        out.append(_judge("streams", f"full stdout (/dev/full): {cmd[0]}", t0, _one_error(proc, 3)))
    t0 = time.perf_counter()
    proc = subprocess.run(EXE + ["run", str(scn), "--out", str(tmp / "ascii")], capture_output=True,
                          env=_env(PYTHONIOENCODING="ascii", LANG="C", LC_ALL="C"), cwd=tmp)
    out.append(_judge("streams", "ASCII terminal", t0, _one_error(proc, 0)))

    out.append(disk_full_case(tmp, scn))
    return out


def disk_full_case(tmp: Path, scn: Path) -> Outcome:
    """A run into a full file system (a 64 kB tmpfs, mounted where this process may mount)."""
    t0 = time.perf_counter()
    mnt = tmp / "tiny"
    mnt.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)], capture_output=True)
    if mounted.returncode != 0:
        return _judge("streams", "disk full (not run: cannot mount a small tmpfs here)", t0, [])
    try:
        proc = subprocess.run(EXE + ["run", str(scn), "--out", str(mnt / "r"), "--quiet"], capture_output=True,
                              text=True, env=_env(), cwd=tmp)
        left = sorted(p.name for p in mnt.iterdir())
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)
    problems = _one_error(proc, 3) + ([f"left {left}"] if left else [])
    return _judge("streams", "disk full (64 kB tmpfs)", t0, problems)


def _alive(pids: list[int]) -> list[int]:
    alive = []
    for pid in pids:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            continue
        status = Path(f"/proc/{pid}/status")
        if status.exists() and "State:\tZ" in status.read_text():
            continue
        alive.append(pid)
    return alive


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = Path(f"/proc/{p}/task/{p}/children")
        if kids.exists():
            found = [int(x) for x in kids.read_text().split()]
            out += found
            todo += found
    return out


def _wait_for_handler(pid: int, timeout_s: float = 120.0) -> None:
    """Wait until the process catches SIGTERM (its command started; before, Python is still
    importing and a signal has its default action)."""
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        try:
            text = Path(f"/proc/{pid}/status").read_text()
        except OSError:
            return
        caught = int(next(ln.split()[1] for ln in text.splitlines() if ln.startswith("SigCgt:")), 16)
        if caught >> (signal.SIGTERM - 1) & 1:
            return
        time.sleep(0.05)


def signal_case(name: str, cmd: list[str], cwd: Path, wait_s: float, sig: int = signal.SIGTERM) -> tuple[Outcome, dict]:
    """Start a command, send ``sig`` ``wait_s`` after it started its work, and report its exit status, what is left in
    ``cwd`` and the processes left 5 s later."""
    t0 = time.perf_counter()
    before = {p.name for p in cwd.iterdir()}
    p = subprocess.Popen(EXE + cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=_env(), cwd=cwd)
    _wait_for_handler(p.pid)
    time.sleep(wait_s)
    kids = _descendants(p.pid)
    p.send_signal(sig)
    err = p.stderr.read().decode()
    code = p.wait()
    time.sleep(5.0)
    left = sorted({q.name for q in cwd.iterdir()} - before)
    alive = _alive(kids)
    problems = [] if code == 128 + sig else [f"exit {code}"]
    problems += ["traceback"] if "Traceback" in err else []
    problems += [f"left {left}"] if left else []
    problems += [f"{len(alive)} processes alive 5 s later"] if alive else []
    facts = {"case": name, "exit": code, "children_at_signal": len(kids), "left_on_disk": left,
             "alive_5s_later": len(alive), "stderr": _lines(err)[-1:] }
    return _judge("signals", name, t0, problems), facts


def worker_kill_case(tmp: Path) -> tuple[Outcome, dict]:
    """SIGKILL to one worker process of a sweep on two workers, during the first runs: that
    worker's run fails, the other runs, the tables are written, exit 1."""
    t0 = time.perf_counter()
    (tmp / "kw.toml").write_text(SLOW_TOML.replace("duration = 2.0", "duration = 120.0").replace(
        "record = true", "record = false"))
    p = subprocess.Popen(EXE + ["sweep", "kw.toml", "--seeds", "2", "--workers", "2", "--out", "kw", "--quiet"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=_env(), cwd=tmp)
    _wait_for_handler(p.pid)
    worker = None
    t_end = time.monotonic() + 120.0
    while worker is None and time.monotonic() < t_end:  # a pool worker that has started its run
        time.sleep(0.2)
        for pid in _descendants(p.pid):
            if any(Path(tempfile.gettempdir()).glob(f"sliding-star-pool-*/{pid}")):  # it notes its pid first
                worker = pid
    time.sleep(1.0)
    if worker is not None:
        os.kill(worker, signal.SIGKILL)
    err = p.stderr.read().decode()
    code = p.wait()
    rows = list(csv.DictReader((tmp / "kw" / "sweep.csv").open())) if (tmp / "kw" / "sweep.csv").exists() else []
    status = [r["status"] for r in rows]
    problems = [] if worker is not None else ["no worker process found"]
    problems += _one_error(subprocess.CompletedProcess([], code, "", err), 1)
    killed = [st for st in status if "killed by SIGKILL" in st]
    problems += [] if len(status) == 2 and len(killed) == 1 and "ok" in status else [f"statuses {status}"]
    return _judge("signals", "SIGKILL to a sweep's worker", t0, problems), {"case": "SIGKILL to a sweep's worker",
                                                                         "exit": code, "statuses": status}


def signal_cases(tmp: Path) -> tuple[list[Outcome], list[dict]]:
    """SIGTERM during a run, a plan, a sweep on 2 workers and ``replay --web``; SIGINT and SIGHUP
    during a run; SIGKILL to a sweep's worker."""
    (tmp / "s.toml").write_text(SLOW_TOML)
    (tmp / "long.toml").write_text(SLOW_TOML.replace("duration = 2.0", "duration = 60.0"))
    (tmp / "plan.toml").write_text(SLOW_TOML.replace("duration = 2.0", "duration = 3000.0"))
    ok = subprocess.run(EXE + ["run", "s.toml", "--out", "done", "--quiet"], cwd=tmp, env=_env(), capture_output=True)
    assert ok.returncode == 0, ok.stderr
    rows = [("SIGTERM run", ["run", "long.toml", "--out", "r"], 2.0, signal.SIGTERM),
            ("SIGINT run", ["run", "long.toml", "--out", "r"], 2.0, signal.SIGINT),
            ("SIGHUP run", ["run", "long.toml", "--out", "r"], 2.0, signal.SIGHUP),
            ("SIGHUP sweep, 2 workers", ["sweep", "long.toml", "--seeds", "4", "--workers", "2", "--out", "sw"], 5.0,
             signal.SIGHUP),
            ("SIGTERM plan", ["plan", "plan.toml", "--out", "p"], 1.0, signal.SIGTERM),
            ("SIGTERM sweep, 2 workers", ["sweep", "long.toml", "--seeds", "4", "--workers", "2", "--out", "sw"], 5.0,
             signal.SIGTERM),  # runs of 60 s simulated: the workers are busy when the signal comes
            ("SIGTERM replay --web", ["replay", "done", "--web"], 3.0, signal.SIGTERM)]
    outs, facts = [], []
    for name, cmd, wait_s, sig in rows:
        o, f = signal_case(name, cmd, tmp, wait_s, sig)
        outs.append(o)
        facts.append(f)
    o, f = worker_kill_case(tmp)
    return outs + [o], facts + [f]


def viewer_cases(tmp: Path) -> list[Outcome]:
    """``replay --web``: the address printed on its own line, served on 127.0.0.1 only; a port
    held by another server refused with one line and the OS-error status."""
    (tmp / "s.toml").write_text(SLOW_TOML.replace("duration = 2.0", "duration = 0.1"))
    ok = subprocess.run(EXE + ["run", "s.toml", "--out", "done", "--quiet"], cwd=tmp, env=_env(), capture_output=True)
    assert ok.returncode == 0, ok.stderr
    out = []
    t0 = time.perf_counter()
    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        proc = subprocess.run(EXE + ["replay", "done", "--web", "--port", str(port)], cwd=tmp, env=_env(),
                              capture_output=True, text=True, timeout=120)
    out.append(_judge("viewer", "replay --web --port N on a port in use", t0, _one_error(proc, 2)))
    t0 = time.perf_counter()
    p = subprocess.Popen(EXE + ["replay", "done", "--web", "--port", "0"], cwd=tmp, env=_env(), text=True,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    problems = []
    try:
        lines = [p.stdout.readline().strip() for _ in range(2)]
        url = lines[-1]
        if not url.startswith("http://127.0.0.1:"):
            problems.append(f"no address of 127.0.0.1 on a line of its own: {lines}")
        else:
            http_port = int(url.removeprefix("http://127.0.0.1:").split("?")[0])
            with socket.socket() as probe:
                probe.settimeout(30.0)
                for _ in range(60):  # until the viewer listens
                    if probe.connect_ex(("127.0.0.1", http_port)) == 0:
                        break
                    time.sleep(0.5)
                else:
                    problems.append(f"nothing listens at {url}")
            listening = _listening_ports()
            wide = [a for a, port_ in listening if port_ == http_port and a != "127.0.0.1"]
            problems += [f"also listening on {wide}"] if wide else []
    finally:
        p.send_signal(signal.SIGTERM)
        p.wait(30)
    out.append(_judge("viewer", "replay --web prints its address, on 127.0.0.1 only", t0, problems))
    return out


def _listening_ports() -> list[tuple[str, int]]:
    """(IPv4 address, port) of every listening TCP socket of this machine (``/proc/net/tcp``)."""
    found = []
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        if state == "0A":  # LISTEN
            addr, port = local.split(":")
            found.append((socket.inet_ntoa(bytes.fromhex(addr)[::-1]), int(port, 16)))
    return found


def _folder_state(folder: Path) -> str:
    """``complete`` (one run's files, seeds agreeing), ``absent`` or what is wrong."""
    if not folder.exists():
        return "absent"
    names = {p.name for p in folder.iterdir()}
    if names != RUN_FILES - {"figure.png"} | ({"figure.png"} & names) or not {"metrics.json", "scenario.toml"} <= names:
        return f"files {sorted(names)}"
    seed_m = json.loads((folder / "metrics.json").read_text())["seed"]
    seed_s = tomllib.loads((folder / "scenario.toml").read_text())["scenario"]["seed"]
    return "complete" if seed_m == seed_s else f"mixed: seeds {seed_m} and {seed_s}"


def concurrency_cases(tmp: Path, pairs: int = 20, gap_s: float = 0.3) -> tuple[list[Outcome], dict]:
    """Two runs into one folder ``gap_s`` apart, ``pairs`` times (different seeds, so that a mixed
    folder shows); then two default runs started together."""
    (tmp / "s.toml").write_text(SLOW_TOML.replace("duration = 2.0", "duration = 0.5"))
    outs, tally = [], collections.Counter()
    for i in range(pairs):
        t0 = time.perf_counter()
        out = tmp / f"same{i}"
        a = subprocess.Popen(EXE + ["run", "s.toml", "--out", str(out), "--seed", "1", "--quiet"], cwd=tmp,
                             env=_env(), stderr=subprocess.PIPE, text=True)
        time.sleep(gap_s)
        b = subprocess.Popen(EXE + ["run", "s.toml", "--out", str(out), "--seed", "2", "--quiet"], cwd=tmp,
                             env=_env(), stderr=subprocess.PIPE, text=True)
        errs = [a.communicate()[1], b.communicate()[1]]
        codes = sorted([a.returncode, b.returncode])
        state = _folder_state(out)
        strays = [p.name for p in tmp.iterdir() if p.name.startswith(f".same{i}.")]
        problems = [] if codes == [0, 2] else [f"exits {codes}"]
        problems += ["traceback"] if any("Traceback" in e for e in errs) else []
        problems += [] if state == "complete" else [state]
        problems += [f"left {strays}"] if strays else []
        tally[f"exits {codes}"] += 1
        outs.append(_judge("concurrency", f"same folder, pair {i}", t0, problems))
    t0 = time.perf_counter()
    env = _env()
    text = SLOW_TOML.replace("duration = 2.0", "duration = 0.2").replace("record = true", 'record = true\ndir = "d"')
    (tmp / "d.toml").write_text(text)
    procs = [subprocess.Popen(EXE + ["run", "d.toml", "--quiet", "--seed", str(s)], cwd=tmp, env=env,
                              stderr=subprocess.PIPE, text=True) for s in (1, 2, 3)]
    codes = [p.wait() for p in procs]
    folders = sorted((tmp / "d").iterdir()) if (tmp / "d").exists() else []
    states = [_folder_state(f) for f in folders]
    problems = [] if codes == [0, 0, 0] and len(folders) == 3 and set(states) == {"complete"} else [
        f"exits {codes}, folders {[f.name for f in folders]}, {states}"]
    outs.append(_judge("concurrency", "3 default runs at once", t0, problems))
    return outs, dict(tally)


def table(outcomes: list[Outcome]) -> str:
    """Cases by class: how many, how many behaved as documented, the slowest [s]."""
    by: dict[str, list[Outcome]] = collections.defaultdict(list)
    for o in outcomes:
        by[o.klass].append(o)
    rows = [f"{'class':<12} {'cases':>6} {'as documented':>14} {'slowest [s]':>12}", "-" * 47]
    for k, v in by.items():
        rows.append(f"{k:<12} {len(v):>6} {sum(o.ok for o in v):>14} {max(o.seconds for o in v):>12.2f}")
    rows.append(f"{'all':<12} {len(outcomes):>6} {sum(o.ok for o in outcomes):>14}")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    """Run the cases and print the table (and every case that misbehaved)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="in-process cases only")
    ap.add_argument("--pairs", type=int, default=20, help="concurrent pairs into one folder (default 20)")
    args = ap.parse_args(argv)
    root = Path(tempfile.mkdtemp(prefix="sliding-star-hostile-"))
    outcomes = [run_cli_case(c, root / "cli" / f"{i:04d}") for i, c in enumerate(cli_cases())]
    outcomes += [run_api_case(n, chk) for n, chk in api_cases()]
    facts: dict = {}
    if not args.quick:
        for name in ("streams", "signals", "concurrency", "viewer"):
            (root / name).mkdir()
        outcomes += stream_cases(root / "streams")
        outcomes += viewer_cases(root / "viewer")
        sig, facts["signals"] = signal_cases(root / "signals")
        conc, facts["concurrency"] = concurrency_cases(root / "concurrency", args.pairs)
        outcomes += sig + conc
    print(table(outcomes))
    for o in outcomes:
        if not o.ok:
            print(f"NOT AS DOCUMENTED: {o.klass}: {o.name}: {o.detail}")
    for k, v in facts.items():
        print(f"{k}: {json.dumps(v, indent=1)}")
    return 0 if all(o.ok for o in outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())
