"""errors.read_json and errors.os_errors: a file that cannot be read or written is an error naming it."""

import pytest

from colorstation.errors import MeasurementError, PoseError, os_errors, read_json
from colorstation.poses import load_pose


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "file not found"),
        ("{", "not valid JSON"),
        (b"\xff\xfe{}", "not valid JSON"),
        ("[" * 100_000, "nested too deeply"),
    ],
)
def test_unreadable_json_names_the_file_and_what_it_should_be(tmp_path, content, message):
    path = tmp_path / "pose.json"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(PoseError, match=message) as error:
        read_json(path, PoseError, "a pose JSON file")
    assert error.value.file == str(path) and error.value.expected == "a pose JSON file"


def test_a_directory_is_not_a_pose_file(tmp_path):
    with pytest.raises(PoseError, match="cannot be read") as error:
        load_pose(tmp_path)
    assert error.value.file == str(tmp_path)


def test_a_json_file_reads_as_its_content(tmp_path):
    path = tmp_path / "data.json"
    path.write_text('{"a": [1, 2.5]}')
    assert read_json(path, PoseError, "data") == {"a": [1, 2.5]}


def test_os_errors_turn_a_failing_call_into_an_error_naming_the_file(tmp_path):
    with pytest.raises(MeasurementError, match=r"cannot open the journal \(") as error:
        with os_errors(MeasurementError, "cannot open the journal", file=tmp_path / "j", expected="a writable dir"):
            (tmp_path / "missing" / "j").open()
    assert error.value.file == str(tmp_path / "j") and error.value.expected == "a writable dir"
