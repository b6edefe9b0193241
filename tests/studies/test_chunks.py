"""Dask tasks of useful size: tiny rows are chunked, long rows stay single, groups stay together."""
from types import SimpleNamespace

from sensorplan.studies.engine import Chunker, groups_of


def _tasks(n, scene=None):
    return [SimpleNamespace(point={"scene": scene if scene is not None else i % 2, "i": i}) for i in range(n)]


def _drain(chunker, row_s):
    sizes = []
    while (chunk := chunker.next()) is not None:
        sizes.append(len(chunk[1]))
        chunker.observe([{"elapsed_s": row_s}] * len(chunk[1]))
    return sizes


def test_tiny_rows_are_chunked_and_every_row_goes_out_once():
    todo = _tasks(1000, scene=0)
    chunker = Chunker(todo, slots=2, groups=[None] * len(todo))
    sizes = _drain(chunker, row_s=0.01)
    assert sum(sizes) == 1000 and sizes[0] == 1 and max(sizes) == Chunker.MAX_ROWS


def test_long_rows_stay_single_and_few_rows_still_fill_both_workers():
    todo = _tasks(6, scene=0)
    assert _drain(Chunker(todo, 2, [None] * 6), row_s=30.0) == [1] * 6
    assert _drain(Chunker(todo, 2, [None] * 6), row_s=0.001) == [1] * 6  # 6 rows < 2 chunks per slot each


def test_groups_alternate_and_never_mix():
    class Shared:
        shared_by = ("scene",)

    todo = _tasks(40)
    chunker = Chunker(todo, 2, groups_of(Shared, todo))
    seen = []
    while (chunk := chunker.next()) is not None:
        group, tasks = chunk
        assert {t.point["scene"] for t in tasks} == {group[0]}
        seen.append(group)
        chunker.observe([{"elapsed_s": 0.1}] * len(tasks))
    assert seen[:2] == [(0,), (1,)]
