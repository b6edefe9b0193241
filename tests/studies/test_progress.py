"""Progress: a tqdm bar with failures on a terminal, plain log lines otherwise, nothing when quiet."""
import io

from sensorplan.studies.progress import Progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def _drive(stream, quiet=False):
    progress = Progress("toy", 3, skipped=2, quiet=quiet, stream=stream)
    for ok in (True, False, True):
        progress.update(ok)
    progress.close()
    return stream.getvalue()


def test_terminal_gets_a_tqdm_bar_with_counts_and_failures():
    text = _drive(Terminal())
    assert "3/3" in text and "failed=1" in text and "2 rows already stored" in text
    assert "\r" in text  # redrawn in place


def test_pipes_get_plain_lines():
    lines = _drive(io.StringIO()).splitlines()
    assert lines[0] == "[toy] 2 rows already stored, 3 to compute"
    assert lines[-1].startswith("[toy] 3/3 rows, 1 failed,") and "eta" in lines[-1]
    assert all("\r" not in line for line in lines)


def test_quiet_prints_nothing():
    assert _drive(Terminal(), quiet=True) == "" and _drive(io.StringIO(), quiet=True) == ""


def test_a_reproduction_names_the_study_and_counts_all_rows():
    from sensorplan.studies.progress import Reproduction

    overall = Reproduction({"first": 2, "second": 3})
    stream = io.StringIO()
    for name, rows in overall.rows.items():
        progress = Progress(name, rows, stream=stream, overall=overall)
        for _ in range(rows):
            progress.update(True)
        progress.close()
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("[1/2 first]") and any(line.startswith("[2/2 second]") for line in lines)
    assert "all studies 5/5 rows" in lines[-1] and "eta 0 s at the mean row time so far" in lines[-1]
    assert "all studies 1/5 rows" in stream.getvalue()
