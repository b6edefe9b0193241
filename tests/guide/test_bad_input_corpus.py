"""The bad-input corpus: every malformed input is a typed, one-line error naming its field.

CLI cases run ``sensorplan.studies.cli.main`` in-process (a few also through
the installed ``sensorplan`` script) from an empty working folder, and assert:
exit status 2, exactly one line on stderr that names the field, nothing on
stdout, no traceback, and no file left behind (the ``--out`` folder is never
created). API cases assert an :class:`InputError` whose ``.field`` is right.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sensorplan.models.errors import InputError
from sensorplan.studies import cli

# ---------------------------------------------------------------- input files

GOOD_LQ = {"A": [[[1.0, 0.1], [0.0, 1.0]], [[0.9, 0.0], [0.1, 1.0]]],
           "B": [[[0.0], [1.0]], [[1.0], [0.0]]],
           "Q": [[[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0], [0.0, 1.0]]],
           "R": [[[1.0]], [[1.0]]], "Pf": [[1.0, 0.0], [0.0, 1.0]], "x0": [1.0, 0.0], "N": 5}


def _lq(**changes) -> str:
    data = {**GOOD_LQ, **changes}
    return json.dumps({k: v for k, v in data.items() if v is not None})


BROKEN_STUDY = "import nonexistent_module_xyz\n"
NO_STUDY = "X = 1\n"

FILES = {
    "lq_nonsquare_A.json": _lq(A=[[[1.0, 0.1, 0.0], [0.0, 1.0, 0.0]], GOOD_LQ["A"][1]]),
    "lq_bad_B.json": _lq(B=[[[0.0], [1.0]], [[1.0, 0.0, 2.0]]]),
    "lq_indefinite_Q.json": _lq(Q=[[[1.0, 0.0], [0.0, -1.0]], GOOD_LQ["Q"][1]]),
    "lq_singular_R.json": _lq(R=[[[1.0]], [[0.0]]]),
    "lq_nonsymmetric_Pf.json": _lq(Pf=[[1.0, 2.0], [0.0, 1.0]]),
    "lq_N0.json": _lq(N=0),
    "lq_N_float.json": _lq(N=2.5),
    "lq_x0_length.json": _lq(x0=[1.0, 0.0, 3.0]),
    "lq_unknown_key.json": json.dumps({**GOOD_LQ, "horizon": 3}),
    "lq_missing_key.json": _lq(Pf=None),
    "lq_nan.json": _lq(x0=[float("nan"), 0.0]).replace("NaN", "NaN"),
    "lq_list.json": "[1, 2, 3]",
    "lq_bad.json": '{"A": [[1, 2]',
    "lq_bad.toml": "A = [[1, 2]\nB = ",
    "obstacles_bad.json": "[[[0, 0], [1, 0]",
    "obstacles_short.json": "[[[0, 0], [1, 0]]]",
    "obstacles_bowtie.json": "[[[3, 3], [5, 5], [5, 3], [3, 5]]]",
    "config_bad.toml": "grid = {goal_x = [1,",
    "config_unknown.toml": "colour = 'red'\n",
    "config_axis.toml": "[grid]\nspeed = [1.0]\n",
    "config.txt": "grid = {}\n",
    "broken_study.py": BROKEN_STUDY,
    "no_study.py": NO_STUDY,
    "study.txt": "not python",
    "plugin_broken.py": "raise RuntimeError('broken plugin')\n",
    "a_file": "x",
}

# ---------------------------------------------------------------- CLI corpus

# (id, argv, field named on stderr). {d} is the working folder with FILES.
CLI_CASES = [
    # solve unicycle
    ("unicycle-start-length", "solve unicycle --start 1,2", "--start"),
    ("unicycle-start-text", "solve unicycle --start a,b,c", "--start"),
    ("unicycle-goal-nan", "solve unicycle --goal 1,2,nan", "--goal"),
    ("unicycle-goal-inf", "solve unicycle --goal inf,0,0", "--goal"),
    ("unicycle-obstacle-2-corners", "solve unicycle --obstacle 0,0;1,1", "--obstacle"),
    ("unicycle-obstacle-text", "solve unicycle --obstacle 0,0;1,x;2,2", "--obstacle"),
    ("unicycle-obstacle-self-intersecting", "solve unicycle --obstacle 3,3;5,5;5,3;3,5", "--obstacle"),
    ("unicycle-start-inside-obstacle", "solve unicycle --obstacle=-1,-1;1,-1;1,1;-1,1", "--start"),
    ("unicycle-goal-inside-obstacle", "solve unicycle --goal 5,5,0 --obstacle 4,4;6,4;6,6;4,6", "--goal"),
    ("unicycle-obstacles-missing-file", "solve unicycle --obstacles {d}/nope.json", "--obstacles"),
    ("unicycle-obstacles-bad-json", "solve unicycle --obstacles {d}/obstacles_bad.json", "--obstacles"),
    ("unicycle-obstacles-2-corners", "solve unicycle --obstacles {d}/obstacles_short.json", "--obstacles"),
    ("unicycle-obstacles-self-intersecting", "solve unicycle --obstacles {d}/obstacles_bowtie.json", "--obstacles"),
    ("unicycle-intervals-zero", "solve unicycle --intervals 0", "--intervals"),
    ("unicycle-intervals-float", "solve unicycle --intervals 2.5", "--intervals"),
    ("unicycle-clearance-negative", "solve unicycle --clearance -1", "--clearance"),
    ("unicycle-clearance-nan", "solve unicycle --clearance nan", "--clearance"),
    ("unicycle-unknown-option", "solve unicycle --speed 3", "--speed"),
    ("solve-unknown-target", "solve pendulum", "pendulum"),
    # solve switched-lq --problem files
    ("lq-nonsquare-A", "solve switched-lq --problem {d}/lq_nonsquare_A.json", "A[1]"),
    ("lq-wrong-B-shape", "solve switched-lq --problem {d}/lq_bad_B.json", "B[2]"),
    ("lq-indefinite-Q", "solve switched-lq --problem {d}/lq_indefinite_Q.json", "Q[1]"),
    ("lq-singular-R", "solve switched-lq --problem {d}/lq_singular_R.json", "R[2]"),
    ("lq-nonsymmetric-Pf", "solve switched-lq --problem {d}/lq_nonsymmetric_Pf.json", "Pf"),
    ("lq-N-zero", "solve switched-lq --problem {d}/lq_N0.json", "N"),
    ("lq-N-float", "solve switched-lq --problem {d}/lq_N_float.json", "N"),
    ("lq-x0-length", "solve switched-lq --problem {d}/lq_x0_length.json", "x0"),
    ("lq-x0-nan", "solve switched-lq --problem {d}/lq_nan.json", "x0"),
    ("lq-unknown-key", "solve switched-lq --problem {d}/lq_unknown_key.json", "horizon"),
    ("lq-missing-key", "solve switched-lq --problem {d}/lq_missing_key.json", "Pf"),
    ("lq-not-a-table", "solve switched-lq --problem {d}/lq_list.json", "--problem"),
    ("lq-missing-file", "solve switched-lq --problem {d}/nope.json", "--problem"),
    ("lq-unreadable-folder", "solve switched-lq --problem {d}", "--problem"),
    ("lq-bad-json", "solve switched-lq --problem {d}/lq_bad.json", "--problem"),
    ("lq-bad-toml", "solve switched-lq --problem {d}/lq_bad.toml", "--problem"),
    ("lq-horizon-zero", "solve switched-lq --horizon 0", "--horizon"),
    ("lq-x0-option-length", "solve switched-lq --x0 1,2,3", "--x0"),
    ("lq-x0-option-nan", "solve switched-lq --x0 nan,1", "--x0"),
    ("lq-seed-text", "solve switched-lq --seed abc", "--seed"),
    ("lq-unknown-method", "solve switched-lq --method magic", "--method"),
    # verify
    ("verify-unknown-check", "verify no_such_check", "NAME"),
    ("verify-seed-text", "verify --seed abc", "--seed"),
    ("verify-plugin-missing", "verify --plugin {d}/nope.py", "--plugin"),
    ("verify-plugin-not-python", "verify --plugin {d}/study.txt", "--plugin"),
    ("verify-plugin-raises", "verify --plugin {d}/plugin_broken.py", "--plugin"),
    # study run / report / reproduce
    ("study-unknown", "study run no_such_study --out {d}/out", "study"),
    ("study-file-missing", "study run {d}/nope.py --out {d}/out", "study"),
    ("study-file-broken", "study run {d}/broken_study.py --out {d}/out", "study"),
    ("study-file-no-STUDY", "study run {d}/no_study.py --out {d}/out", "study"),
    ("study-set-no-equals", "study run demo --quick --set goal_x --out {d}/out", "--set"),
    ("study-set-unknown-axis", "study run demo --quick --set speed=1,2 --out {d}/out", "--set"),
    ("study-set-empty-value", "study run demo --quick --set goal_x=1,,2 --out {d}/out", "--set"),
    ("study-set-not-a-number", "study run demo --quick --set goal_x=far --out {d}/out", "--set"),
    ("study-set-replicates-zero", "study run demo --quick --set replicates=0 --out {d}/out", "--set"),
    ("study-config-missing", "study run demo --config {d}/nope.toml --out {d}/out", "--config"),
    ("study-config-bad-toml", "study run demo --config {d}/config_bad.toml --out {d}/out", "--config"),
    ("study-config-unknown-key", "study run demo --config {d}/config_unknown.toml --out {d}/out", "--config"),
    ("study-config-unknown-axis", "study run demo --config {d}/config_axis.toml --out {d}/out", "--config"),
    ("study-config-format", "study run demo --config {d}/config.txt --out {d}/out", "--config"),
    ("study-workers-zero", "study run demo --quick --workers 0 --out {d}/out", "--workers"),
    ("study-workers-negative", "study run demo --quick --workers -2 --out {d}/out", "--workers"),
    ("study-workers-text", "study run demo --quick --workers many --out {d}/out", "--workers"),
    ("study-workers-and-scheduler", "study run demo --workers 1 --scheduler tcp://h:1 --out {d}/out", "--scheduler"),
    ("study-scheduler-not-address", "study run demo --quick --scheduler nowhere --out {d}/out", "--scheduler"),
    ("study-seed-negative", "study run demo --quick --seed -1 --out {d}/out", "--seed"),
    ("study-replicates-zero", "study run demo --quick --replicates 0 --out {d}/out", "replicates"),
    ("study-out-unwritable", "study run demo --quick --out /proc/sensorplan_out", "--out"),
    ("reproduce-seed-negative", "reproduce --quick --seed -1 --out {d}/out", "--seed"),
    ("study-out-is-file", "study run demo --quick --out {d}/a_file", "--out"),
    ("study-report-no-run", "study report demo --out {d}/out", "--out"),
    ("reproduce-unknown-only", "reproduce --quick --only no_such_study --out {d}/out", "--only"),
]


# ---------------------------------------------------------------- hostile inputs (the boundary layer)

DEEP_PATH = "/".join(["d" * 200] * 22)  # 4,400 characters


def _store(path: Path, study: str) -> None:
    """A results store of ``study`` (as a sweep leaves it), written through the store itself."""
    from sensorplan.studies import store as stores

    path.parent.mkdir(parents=True, exist_ok=True)
    with stores.Store(path.parent, writer=True) as store:
        store.start_run(study, {"study": study})


def _foreign_sqlite(path: Path) -> None:
    import sqlite3

    with sqlite3.connect(path) as conn:
        conn.execute("CREATE TABLE customers (id INTEGER PRIMARY KEY, name TEXT)")
        conn.execute("INSERT INTO customers VALUES (1, 'Ada')")
    conn.close()


def _folder_with(name: str, make):
    def build(folder: Path) -> None:
        folder.mkdir(exist_ok=True)
        make(folder / name)
    return build


def _corners(n: int) -> list:
    return [[5 + 1.5 * math.cos(2 * math.pi * k / n), 2 + 1.5 * math.sin(2 * math.pi * k / n)] for k in range(n)]


def _write(text_or_bytes):
    def make(path: Path) -> None:
        if isinstance(text_or_bytes, bytes):
            path.write_bytes(text_or_bytes)
        else:
            path.write_text(text_or_bytes)
    return make


def _sparse(size: int):
    def make(path: Path) -> None:
        with open(path, "wb") as handle:
            handle.truncate(size)
    return make


def _live_lock(path: Path) -> None:
    import os
    import socket

    path.write_text(f"{os.getppid()} {socket.gethostname()} 0\\n")  # the pytest parent: alive


def _deep(depth: int) -> str:
    return "[" * depth + "]" * depth


_GRID_250 = ",".join(str(4.0 + k) for k in range(250))
_CONFIG_HUGE = "[grid]\n" + "".join(f"{a} = [{_GRID_250}]\n" for a in ("goal_x", "goal_y", "goal_heading_deg",
                                                                     "v_max", "w_max_deg"))
_PLUGIN_CHECK = "from sensorplan.studies.verify import register_check\n@register_check('{name}')\ndef c(rng):\n    {body}\n"

# files made only for the cases that name them (some are large or odd)
LAZY_FILES = {
    "lq_garbage.json": _write(bytes(range(256)) * 40),
    "lq_deep.json": _write('{"A": ' + _deep(10_000) + "}"),
    "lq_deep.toml": _write("A = " + _deep(10_000) + "\n"),
    "lq_deep_matrix.json": _write(_lq(A=[json.loads(_deep(900)), GOOD_LQ["A"][1]])),
    "lq_N_inf.json": _write(_lq().replace('"N": 5', '"N": Infinity')),
    "lq_N_inf.toml": _write('A = [[[1.0]]]\nB = [[[1.0]]]\nQ = [[[1.0]]]\nR = [[[1.0]]]\nPf = [[1.0]]\n'
                            'x0 = [1.0]\nN = inf\n'),
    "lq_N_int64.json": _write(_lq().replace('"N": 5', '"N": 99999999999999999999')),
    "lq_N_huge.toml": _write('A = [[[1.0]]]\nB = [[[1.0]]]\nQ = [[[1.0]]]\nR = [[[1.0]]]\nPf = [[1.0]]\n'
                             'x0 = [1.0]\nN = 9223372036854775807\n'),
    "lq_x0_1e400.json": _write(_lq().replace('"x0": [1.0, 0.0]', '"x0": [1e400, 0.0]')),
    "lq_A_text.json": _write(_lq(A="identity")),
    "lq_huge_file.json": _sparse(17 * 2**20),
    "obstacles_10k.json": _write(json.dumps([_corners(10_000)])),
    "obstacles_many.json": _write(json.dumps([[[x, 0.0], [x + 0.1, 0.0], [x, 0.1]] for x in range(20, 300)])),
    "obstacles_deep.json": _write(_deep(50_000)),
    "obstacles_garbage.json": _write(b"\\xff\\xfe\\x00garbage" * 100),
    "obstacles_huge_file.json": _sparse(17 * 2**20),
    "config_inf.toml": _write("[grid]\ngoal_x = [inf]\n"),
    "config_nan.json": _write('{"grid": {"goal_x": [NaN]}}'),
    "config_int64.toml": _write("[grid]\ngoal_x = [1" + "0" * 400 + "]\n"),
    "config_seed_huge.toml": _write("seed = 99999999999999999999\n"),
    "config_seed_negative.json": _write('{"seed": -1}'),
    "config_replicates_huge.toml": _write("replicates = 10000000000\n"),
    "config_deep.json": _write('{"grid": {"goal_x": ' + _deep(100_000) + "}}"),
    "config_garbage.toml": _write(bytes(range(256))),
    "config_grid_huge.toml": _write(_CONFIG_HUGE),
    "config_huge_file.json": _sparse(17 * 2**20),
    "study_exit0.py": _write("import sys\nsys.exit(0)\n"),
    "study_exit1.py": _write("raise SystemExit(1)\n"),
    "study_raises.py": _write("raise ValueError('no')\n"),
    "plugin_exit0.py": _write("import sys\nsys.exit(0)\n"),
    "plugin_check_raises.py": _write(_PLUGIN_CHECK.format(name="hostile_raises", body="raise ValueError('bad')")),
    "plugin_check_none.py": _write(_PLUGIN_CHECK.format(name="hostile_none", body="return None")),
    "plugin_check_exit.py": _write(_PLUGIN_CHECK.format(name="hostile_exit", body="raise SystemExit(0)")),
    "out_garbage": _folder_with("results.sqlite", _write(b"this is not a database" * 50)),
    "out_folder_store": _folder_with("results.sqlite", lambda p: p.mkdir()),
    "out_foreign": _folder_with("results.sqlite", _foreign_sqlite),
    "out_truncated": _folder_with("results.sqlite", _write(b"SQLite format 3\\x00" + b"\\x00" * 50)),
    "out_other_study": _folder_with("results.sqlite", lambda p: _store(p, "mc-variance")),
    "out_lock_dir": _folder_with("results.sqlite.lock", lambda p: p.mkdir()),
    "out_live_lock": _folder_with("results.sqlite.lock", _live_lock),
}

HOSTILE_CASES = [
    # problem files: binary garbage, deep nesting, inf, integers beyond int64, size
    ("lq-problem-binary", "solve switched-lq --problem {d}/lq_garbage.json", "--problem"),
    ("lq-problem-deep-json", "solve switched-lq --problem {d}/lq_deep.json", "--problem"),
    ("lq-problem-deep-toml", "solve switched-lq --problem {d}/lq_deep.toml", "--problem"),
    ("lq-problem-deep-matrix", "solve switched-lq --problem {d}/lq_deep_matrix.json", "A"),
    ("lq-problem-N-inf-json", "solve switched-lq --problem {d}/lq_N_inf.json", "N"),
    ("lq-problem-N-inf-toml", "solve switched-lq --problem {d}/lq_N_inf.toml", "N"),
    ("lq-problem-N-beyond-int64", "solve switched-lq --problem {d}/lq_N_int64.json", "N"),
    ("lq-problem-N-int64-max", "solve switched-lq --problem {d}/lq_N_huge.toml", "N"),
    ("lq-problem-x0-overflowing-literal", "solve switched-lq --problem {d}/lq_x0_1e400.json", "x0"),
    ("lq-problem-A-text", "solve switched-lq --problem {d}/lq_A_text.json", "A"),
    ("lq-problem-17MB", "solve switched-lq --problem {d}/lq_huge_file.json", "--problem"),
    # numbers on the command line
    ("lq-horizon-beyond-int64", "solve switched-lq --horizon 99999999999999999999", "--horizon"),
    ("lq-horizon-1e23-digits", "solve switched-lq --horizon 100000000000000000000000", "--horizon"),
    ("lq-horizon-1e23", "solve switched-lq --horizon 1e23", "--horizon"),
    ("lq-horizon-inf", "solve switched-lq --horizon inf", "--horizon"),
    ("lq-horizon-huge", "solve switched-lq --horizon 1000000", "--horizon"),
    ("lq-horizon-1000-digits", "solve switched-lq --horizon " + "9" * 1000, "--horizon"),
    ("lq-seed-negative", "solve switched-lq --seed=-1", "--seed"),
    ("lq-seed-beyond-int64", "solve switched-lq --seed 99999999999999999999", "--seed"),
    ("lq-x0-inf", "solve switched-lq --x0 inf,0", "--x0"),
    ("lq-x0-1e400", "solve switched-lq --x0 1e400,0", "--x0"),
    ("unicycle-intervals-beyond-int64", "solve unicycle --intervals 99999999999999999999", "--intervals"),
    ("unicycle-intervals-huge", "solve unicycle --intervals 100000", "--intervals"),
    ("unicycle-intervals-inf", "solve unicycle --intervals inf", "--intervals"),
    ("unicycle-clearance-inf", "solve unicycle --clearance inf", "--clearance"),
    # obstacles that would take many GB
    ("unicycle-obstacle-10k-corners", "solve unicycle --obstacle " + ";".join(f"{x:.5f},{y:.5f}" for x, y in
                                                                          _corners(10_000)), "--obstacle"),
    ("unicycle-obstacles-10k-corners", "solve unicycle --obstacles {d}/obstacles_10k.json", "--obstacles"),
    ("unicycle-obstacles-many-polygons", "solve unicycle --obstacles {d}/obstacles_many.json", "--obstacles"),
    ("unicycle-obstacles-deep", "solve unicycle --obstacles {d}/obstacles_deep.json", "--obstacles"),
    ("unicycle-obstacles-binary", "solve unicycle --obstacles {d}/obstacles_garbage.json", "--obstacles"),
    ("unicycle-obstacles-17MB", "solve unicycle --obstacles {d}/obstacles_huge_file.json", "--obstacles"),
    # verify: seeds, plugins that exit or whose checks misbehave
    ("verify-seed-negative", "verify --seed=-1", "--seed"),
    ("verify-seed-beyond-int64", "verify --seed 99999999999999999999", "--seed"),
    ("verify-seed-float", "verify --seed 1.5", "--seed"),
    ("verify-plugin-sys-exit-0", "verify --plugin {d}/plugin_exit0.py", "--plugin"),
    ("verify-plugin-check-raises", "verify --plugin {d}/plugin_check_raises.py", "hostile_raises"),
    ("verify-plugin-check-returns-none", "verify --plugin {d}/plugin_check_none.py", "hostile_none"),
    ("verify-plugin-check-exits", "verify --plugin {d}/plugin_check_exit.py", "hostile_exit"),
    # study files
    ("study-file-sys-exit-0", "study run {d}/study_exit0.py --out {d}/out", "study"),
    ("study-file-raise-SystemExit-1", "study run {d}/study_exit1.py --out {d}/out", "study"),
    ("study-file-raises", "study run {d}/study_raises.py --out {d}/out", "study"),
    # configs
    ("study-config-inf", "study run demo --config {d}/config_inf.toml --out {d}/out", "--config"),
    ("study-config-nan-json", "study run demo --config {d}/config_nan.json --out {d}/out", "--config"),
    ("study-config-int-beyond-int64", "study run demo --config {d}/config_int64.toml --out {d}/out", "--config"),
    ("study-config-seed-beyond-int64", "study run demo --config {d}/config_seed_huge.toml --out {d}/out", "seed"),
    ("study-config-seed-negative", "study run demo --config {d}/config_seed_negative.json --out {d}/out", "seed"),
    ("study-config-replicates-huge", "study run demo --config {d}/config_replicates_huge.toml --out {d}/out",
     "replicates"),
    ("study-config-deep", "study run demo --config {d}/config_deep.json --out {d}/out", "--config"),
    ("study-config-binary", "study run demo --config {d}/config_garbage.toml --out {d}/out", "--config"),
    ("study-config-17MB", "study run demo --config {d}/config_huge_file.json --out {d}/out", "--config"),
    ("study-config-grid-250-on-5-axes", "study run demo --config {d}/config_grid_huge.toml --out {d}/out",
     "--config"),
    # sizes of --set grids and counts
    ("study-set-250-values-on-5-axes", "study run demo --out {d}/out " + " ".join(
        f"--set {a}={_GRID_250}" for a in ("goal_x", "goal_y", "goal_heading_deg", "v_max", "w_max_deg")), "--set"),
    ("study-set-rows-over-limit", f"study run demo --out {{d}}/out --set goal_x={_GRID_250} --set replicates=5000",
     "--set"),
    ("study-set-1e400", "study run demo --quick --set goal_x=1e400 --out {d}/out", "--set"),
    ("study-set-replicates-beyond-int64", "study run demo --quick --set replicates=99999999999999999999 "
     "--out {d}/out", "--set"),
    ("study-replicates-huge", "study run demo --quick --replicates 10000000 --out {d}/out", "replicates"),
    ("study-seed-beyond-int64", "study run demo --quick --seed 99999999999999999999 --out {d}/out", "--seed"),
    ("study-workers-1000", "study run demo --quick --workers 1000 --out {d}/out", "--workers"),
    ("study-workers-1e20", "study run demo --quick --workers 1e20 --out {d}/out", "--workers"),
    ("study-workers-beyond-int64", "study run demo --quick --workers 100000000000000000000 --out {d}/out",
     "--workers"),
    # schedulers that cannot be used
    ("study-scheduler-tls", "study run demo --quick --scheduler tls://127.0.0.1:8786 --out {d}/out", "--scheduler"),
    ("study-scheduler-ucx", "study run demo --quick --scheduler ucx://127.0.0.1:8786 --out {d}/out", "--scheduler"),
    ("study-scheduler-port-range", "study run demo --quick --scheduler tcp://127.0.0.1:99999 --out {d}/out",
     "--scheduler"),
    ("study-scheduler-refused", "study run demo --quick --scheduler tcp://127.0.0.1:1 --out {d}/out", "--scheduler"),
    # output folders: what is in place of the store, locks, path lengths
    ("study-out-garbage-store", "study run demo --quick --out {d}/out_garbage", "--out"),
    ("study-out-folder-as-store", "study run demo --quick --out {d}/out_folder_store", "--out"),
    ("study-out-foreign-sqlite", "study run demo --quick --out {d}/out_foreign", "--out"),
    ("study-out-truncated-sqlite", "study run demo --quick --out {d}/out_truncated", "--out"),
    ("study-out-other-study", "study run demo --quick --out {d}/out_other_study", "--out"),
    ("study-out-lock-folder", "study run demo --quick --out {d}/out_lock_dir", "--out"),
    ("study-out-live-lock", "study run demo --quick --out {d}/out_live_lock", "--out"),
    ("study-out-300-char-component", "study run demo --quick --out {d}/{long}", "--out"),
    ("study-out-4400-char-path", "study run demo --quick --out {d}/{deep}", "--out"),
    ("study-report-garbage-store", "study report demo --out {d}/out_garbage", "--out"),
    ("study-report-foreign-sqlite", "study report demo --out {d}/out_foreign", "--out"),
    ("study-report-folder-as-store", "study report demo --out {d}/out_folder_store", "--out"),
    ("study-report-other-study", "study report demo --out {d}/out_other_study", "--out"),
    ("study-report-300-char-component", "study report demo --out {d}/{long}", "--out"),
    ("reproduce-4400-char-path", "reproduce --quick --out {d}/{deep}", "--out"),
    ("reproduce-seed-beyond-int64", "reproduce --quick --seed 99999999999999999999 --out {d}/out", "--seed"),
    ("reproduce-workers-1000", "reproduce --quick --workers 1000 --out {d}/out", "--workers"),
]
CLI_CASES += HOSTILE_CASES


def _argv(template: str, folder: Path) -> list[str]:
    for name, make in LAZY_FILES.items():
        if name in template:
            make(folder / name)
    return [part.replace("{d}", str(folder)).replace("{long}", "x" * 300).replace("{deep}", DEEP_PATH)
            for part in template.split()]


def _listing(folder: Path) -> dict[str, str]:
    """Every path under ``folder`` with a digest of its content: nothing created, nothing modified."""
    import hashlib

    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in folder.rglob("*")}


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _assert_one_line_naming(field: str, code, out: str, err: str) -> None:
    lines = err.strip().splitlines()
    assert code == 2, f"exit {code}; stderr: {err}"
    assert "Traceback" not in err
    assert len(lines) == 1, f"expected one stderr line, got {len(lines)}:\n{err}"
    assert field in lines[0], f"stderr does not name {field!r}: {lines[0]}"
    assert out == ""


@pytest.mark.parametrize("argv, field", [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES])
def test_cli_rejects(argv, field, workdir, capfd):
    argv = _argv(argv, workdir)
    before = _listing(workdir)
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse usage errors
        code = exc.code
    out, err = capfd.readouterr()
    _assert_one_line_naming(field, code, out, err)
    assert _listing(workdir) == before, "partial output left behind"


SCRIPT_CASES = ["unicycle-obstacle-self-intersecting", "lq-indefinite-Q", "study-set-unknown-axis",
                "study-out-foreign-sqlite"]


@pytest.mark.parametrize("case", SCRIPT_CASES)
def test_installed_script_rejects(case, workdir):
    """The same through the real entry point: exit code and stderr of a fresh process."""
    _, argv, field = next(c for c in CLI_CASES if c[0] == case)
    argv = _argv(argv, workdir)
    proc = subprocess.run([sys.executable, "-m", "sensorplan.studies.cli", *argv],
                          capture_output=True, text=True, timeout=120, cwd=workdir)
    _assert_one_line_naming(field, proc.returncode, proc.stdout, proc.stderr)
    assert not (workdir / "out").exists()


# ---------------------------------------------------------------- API corpus


def _geometry_cases():
    from shapely import Polygon, box

    from sensorplan.models import geometry as geo

    bowtie = Polygon([(3, 3), (5, 5), (5, 3), (3, 5)])
    square = box(10, 10, 12, 12)
    wall = box(8, 8, 20, 20)
    return [
        ("workspace-zero-width", lambda: geo.Workspace(0.0, 10.0), "workspace"),
        ("workspace-negative-height", lambda: geo.Workspace(10.0, -1.0), "workspace"),
        ("workspace-nan-size", lambda: geo.Workspace(math.nan, 10.0), "workspace"),
        ("workspace-self-intersecting-target", lambda: geo.Workspace(30, 30, (bowtie,)), "targets"),
        ("workspace-self-intersecting-obstacle", lambda: geo.Workspace(30, 30, (square,), (bowtie,)), "obstacles"),
        ("workspace-empty-target", lambda: geo.Workspace(30, 30, (Polygon(),)), "targets"),
        ("workspace-target-inside-obstacle", lambda: geo.Workspace(30, 30, (square,), (wall,)), "targets"),
        ("workspace-target-outside", lambda: geo.Workspace(5, 5, (square,)), "targets"),
        ("workspace-values-length", lambda: geo.Workspace(30, 30, (square,), (), [1.0, 2.0]), "values"),
        ("robot-negative-radius", lambda: geo.Robot(radius=-0.5), "radius"),
        ("robot-self-intersecting-fov", lambda: geo.Robot(fov=((0, 0), (1, 1), (1, 0), (0, 1))), "fov"),
        ("random-workspace-negative", lambda: geo.random_workspace(np.random.default_rng(0), -1, 2), "density"),
        ("random-workspace-too-small", lambda: geo.random_workspace(np.random.default_rng(0), 1, 1, 5, 5),
         "workspace"),
    ]


def _detection_cases():
    from sensorplan.models.detection import detection_probability, detection_probability_gradient

    pose, mean, cov = [0.0, 0.0, 0.0], [2.0, 0.0], np.eye(2)
    return [
        ("cov-non-symmetric", lambda: detection_probability(pose, mean, [[1.0, 0.5], [0.0, 1.0]], 1.0, 3.0), "cov"),
        ("cov-indefinite", lambda: detection_probability(pose, mean, [[1.0, 0.0], [0.0, -1.0]], 1.0, 3.0), "cov"),
        ("cov-singular", lambda: detection_probability(pose, mean, np.zeros((2, 2)), 1.0, 3.0), "cov"),
        ("cov-shape", lambda: detection_probability(pose, mean, np.eye(3), 1.0, 3.0), "cov"),
        ("cov-nan", lambda: detection_probability(pose, mean, [[math.nan, 0], [0, 1]], 1.0, 3.0), "cov"),
        ("gradient-cov-indefinite",
         lambda: detection_probability_gradient(pose, mean, [[1.0, 2.0], [2.0, 1.0]], 1.0, 3.0), "cov"),
        ("pose-length", lambda: detection_probability([0.0, 0.0], mean, cov, 1.0, 3.0), "pose"),
        ("mean-text", lambda: detection_probability(pose, ["a", "b"], cov, 1.0, 3.0), "mean"),
        ("alpha-zero", lambda: detection_probability(pose, mean, cov, 0.0, 3.0), "alpha"),
        ("alpha-too-wide", lambda: detection_probability(pose, mean, cov, 7.0, 3.0), "alpha"),
        ("gamma-negative", lambda: detection_probability(pose, mean, cov, 1.0, -3.0), "gamma"),
    ]


def _ocp():
    from sensorplan.ocp.problem import OCP

    ocp = OCP(N=4, T=1.0)
    x = ocp.state("x", 1)
    u = ocp.control("u", 1)
    ocp.set_ode(u)
    ocp.add_stage_cost(u ** 2 + x ** 2)
    ocp.subject_to_initial(x == 1.0)
    return ocp


def _ocp_cases():
    from sensorplan.ocp.problem import OCP, FreeTime
    from sensorplan.models.switched import SwitchedLQ

    return [
        ("ocp-N-zero", lambda: OCP(N=0, T=1.0), "N"),
        ("ocp-free-time-bounds", lambda: OCP(N=4, T=FreeTime(guess=1.0, lb=2.0, ub=1.0)), "T"),
        ("ocp-unknown-solver", lambda: _ocp().solve(solver="magic"), "solver"),
        ("ocp-solver-options-not-a-dict", lambda: _ocp().solve(options=[("ipopt.tol", 1e-8)]), "options"),
        ("ocp-unknown-solver-option", lambda: _ocp().solve(options={"ipopt.no_such_option": 1}), "options"),
        ("ocp-unknown-parameter", lambda: _ocp().solve(params={"p": 1.0}), "params"),
        ("switched-lq-modes-mismatch",
         lambda: SwitchedLQ.from_matrices(GOOD_LQ["A"], GOOD_LQ["B"][:1], GOOD_LQ["Q"], GOOD_LQ["R"],
                                          GOOD_LQ["Pf"], GOOD_LQ["x0"], 3), "B"),
    ]


API_CASES = _geometry_cases() + _detection_cases() + _ocp_cases()


@pytest.mark.parametrize("call, field", [c[1:] for c in API_CASES], ids=[c[0] for c in API_CASES])
def test_api_rejects(call, field):
    with pytest.raises(InputError) as info:
        call()
    assert info.value.field == field, f"field {info.value.field!r}, expected {field!r}: {info.value}"
    assert "\n" not in str(info.value)


def test_corpus_size():
    assert len(CLI_CASES) + len(API_CASES) >= 30


# ---------------------------------------------------------------- numeric failures: exit 3, valid JSON

SOLVER_CASES = [
    ("lq-x0-overflow-exact", "solve switched-lq --x0 1e300,-1e300 --json"),
    ("lq-x0-overflow-sdre", "solve switched-lq --method sdre --x0 1e300,-1e300 --json"),
    ("lq-x0-overflow-text", "solve switched-lq --x0 1e300,-1e300"),
]


@pytest.mark.parametrize("argv", [c[1] for c in SOLVER_CASES], ids=[c[0] for c in SOLVER_CASES])
def test_non_finite_cost_is_a_solver_failure(argv, workdir, capfd):
    """A cost of NaN or inf is a failure (exit 3, its status on one line), never a number; JSON stays JSON."""
    code = cli.main(_argv(argv, workdir))
    out, err = capfd.readouterr()
    assert code == 3, err
    # a slow machine may add the solver's own progress lines ("exact: step k/N, ..."); the error is one line
    lines = [line for line in err.strip().splitlines() if not line.startswith("exact: step ")]
    assert len(lines) == 1 and "non-finite cost" in lines[0] and "Traceback" not in err
    if "--json" in argv:
        result = json.loads(out, parse_constant=lambda name: pytest.fail(f"bare {name} in JSON"))
        assert result["status"] == "non-finite cost"


# ---------------------------------------------------------------- API boundary


def _boundary_cases():
    from sensorplan.models import validation
    from sensorplan.models.switched import SwitchedLQ
    from sensorplan.ocp.problem import OCP
    from sensorplan.studies import cluster, engine, grid, store, verify

    demo = engine.load_study("demo")
    lq = dict(GOOD_LQ)
    return [
        ("positive-int-beyond-int64", lambda: validation.positive_int("N", 10**30), "N"),
        ("positive-int-inf", lambda: validation.positive_int("N", math.inf), "N"),
        ("switched-lq-N-inf", lambda: SwitchedLQ.from_dict({**lq, "N": math.inf}), "N"),
        ("switched-lq-N-huge", lambda: SwitchedLQ.from_dict({**lq, "N": 10**12}), "N"),
        ("ocp-N-beyond-int64", lambda: OCP(N=10**30, T=1.0), "N"),
        ("plan-seed-negative", lambda: engine.make_plan(demo, quick=True, seed=-1), "--seed"),
        ("plan-seed-beyond-int64", lambda: engine.make_plan(demo, quick=True, seed=2**64), "--seed"),
        ("plan-rows-over-limit", lambda: grid.check_size({"a": range(1000), "b": range(1000)}, 2, "grid"), "grid"),
        ("axis-int-beyond-int64", lambda: grid.check_axis("a", [2**70], "grid"), "grid"),
        ("verify-seed-negative", lambda: verify.run_checks(["x"], seed=-1), "seed"),
        ("scheduler-tls", lambda: cluster.parse_address("tls://127.0.0.1:8786"), "--scheduler"),
        ("scheduler-no-port", lambda: cluster.parse_address("tcp://127.0.0.1"), "--scheduler"),
        ("path-component-300", lambda: validation.path_name("--out", "x" * 300), "--out"),
        ("path-4400", lambda: validation.path_name("--out", DEEP_PATH), "--out"),
        ("path-nul", lambda: validation.path_name("--out", "a\0b"), "--out"),
        ("store-garbage", lambda: store.inspect(Path(__file__)), "--out"),
    ]


@pytest.mark.parametrize("case", _boundary_cases(), ids=lambda c: c[0])
def test_api_boundary_rejects(case):
    _, call, field = case
    with pytest.raises(InputError) as info:
        call()
    assert info.value.field == field, f"field {info.value.field!r}, expected {field!r}: {info.value}"
    assert "\n" not in str(info.value)


def test_hostile_corpus_size():
    """At least 60 hostile cases beside the original corpus (CLI, exit-3 and API)."""
    assert len(HOSTILE_CASES) + len(SOLVER_CASES) + len(_boundary_cases()) >= 60


def test_corpus_peak_memory_below_2_gb():
    """Run last in this file: no input of the corpus took this process (or a child) above 2 GB."""
    import resource

    peak_kb = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                  resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)
    assert peak_kb < 2 * 2**20, f"peak resident memory {peak_kb / 2**20:.2f} GB"


def test_debug_prints_the_full_traceback(workdir, capfd):
    """``--debug`` anywhere on the line: the same exit code and last line, after the full traceback."""
    code = cli.main(["solve", "switched-lq", "--problem", str(workdir / "lq_indefinite_Q.json"), "--debug"])
    _, err = capfd.readouterr()
    assert code == 2 and "Traceback (most recent call last)" in err
    assert err.strip().splitlines()[-1].startswith("sensorplan: error: Q[1]")
