"""Native stdout redirection: what is written to descriptor 1 inside the block goes to the target."""
import os

from sensorplan.models.stdio import native_stdout_redirected, native_stdout_silenced


def test_descriptor_1_goes_to_the_target_and_comes_back(tmp_path, capfd):
    target = tmp_path / "native.txt"
    with open(target, "w") as sink:
        with native_stdout_redirected(sink.fileno()) as original:
            os.write(1, b"banner\n")
            with os.fdopen(original, "w") as out:
                out.write("result\n")
    os.write(1, b"after\n")
    assert target.read_text() == "banner\n"
    assert capfd.readouterr().out == "result\nafter\n"


def test_silenced_block_prints_nothing(capfd):
    with native_stdout_silenced():
        print("python")
        os.write(1, b"native\n")
    assert capfd.readouterr().out == ""
