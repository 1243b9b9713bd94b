"""Finding captures: capture folders, name-matched pairs, CSV/JSONL manifests, and the one-line
errors of a bad input (file and line named). No build runs here."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from real2sim.batch.inputs import default_capture_name, discover_captures, read_manifest
from real2sim.errors import InputFileError

REPO = Path(__file__).resolve().parents[2]


def test_real_capture_folders_with_intrinsics_json(real_capture_dirs):
    captures = discover_captures(real_capture_dirs[0].parent)
    assert [c.name for c in captures] == sorted(d.name for d in real_capture_dirs)
    for capture, folder in zip(captures, sorted(real_capture_dirs)):
        assert capture.color == str(folder.resolve() / "color.png")
        assert capture.depth == str(folder.resolve() / "depth.png")
        assert capture.camera == str(folder.resolve() / "intrinsics.json")
        assert capture.extrinsics is None


def test_example_folder_with_camera_json():
    (capture,) = discover_captures(REPO / "assets" / "examples")
    folder = (REPO / "assets" / "examples" / "tabletop").resolve()
    assert capture.name == "tabletop"
    assert capture.camera == str(folder / "camera.json")
    # INPUT may also be one capture folder itself.
    assert discover_captures(folder) == [capture]


def test_folder_without_camera_uses_the_shared_one_and_sees_extrinsics(tmp_path):
    (tmp_path / "camera.json").write_text("{}")
    for name in ("b", "a"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "color.png").write_bytes(b"")
    (tmp_path / "a" / "extrinsics.json").write_text("{}")
    (tmp_path / "notes").mkdir()  # no colour image: not a capture
    a, b = discover_captures(tmp_path)
    assert (a.name, b.name) == ("a", "b")
    assert a.camera == b.camera == str(tmp_path.resolve() / "camera.json")
    assert a.extrinsics == str(tmp_path.resolve() / "a" / "extrinsics.json")
    # A missing depth image is that capture's own failure (its build exits 3), found later.
    assert b.depth == str(tmp_path.resolve() / "b" / "depth.png")
    assert discover_captures(tmp_path, camera="realsense_d435")[0].camera == "realsense_d435"


def test_name_matched_pairs_with_one_camera_file(tmp_path):
    for name in ("0002_color.png", "0002_depth.png", "0001_color.png", "0001_depth.npy",
                 "camera.json", "0002_camera.json", "readme.txt"):
        (tmp_path / name).write_bytes(b"")
    first, second = discover_captures(tmp_path)
    root = tmp_path.resolve()
    assert (first.name, first.color, first.depth, first.camera) == (
        "0001", str(root / "0001_color.png"), str(root / "0001_depth.npy"),
        str(root / "camera.json"))
    assert second.camera == str(root / "0002_camera.json")  # a pair's own camera wins


def test_depth_without_colour_is_named(tmp_path):
    (tmp_path / "0001_depth.png").write_bytes(b"")
    with pytest.raises(InputFileError, match="0001_depth.png.*0001_color.png"):
        discover_captures(tmp_path)


def test_missing_and_empty_inputs(tmp_path):
    with pytest.raises(InputFileError, match="no such folder or manifest"):
        discover_captures(tmp_path / "nope")
    with pytest.raises(InputFileError, match="no capture found"):
        discover_captures(tmp_path)
    (tmp_path / "list.txt").write_text("")
    with pytest.raises(InputFileError, match=r"\.csv or \.jsonl"):
        discover_captures(tmp_path / "list.txt")


def test_csv_manifest_paths_are_read_against_its_folder(tmp_path):
    sub = tmp_path / "manifests"
    sub.mkdir()
    (sub / "runs.csv").write_text(
        "color,depth,camera,extrinsics\n"
        "../scan/kitchen/color.png,../scan/kitchen/depth.png,cam.json,pose.json\n"
        "\n"
        "frames/0007_color.png,frames/0007_depth.png,realsense_d435,\n"
        "/data/x/rgb.jpg,/data/x/depth.png,,\n")
    frame, kitchen, x = read_manifest(sub / "runs.csv")  # sorted by name
    root = tmp_path.resolve()
    assert (kitchen.name, kitchen.color, kitchen.camera, kitchen.extrinsics) == (
        "kitchen", str(root / "scan/kitchen/color.png"), str(root / "manifests/cam.json"),
        str(root / "manifests/pose.json"))
    assert (frame.name, frame.camera, frame.extrinsics) == ("0007", "realsense_d435", None)
    assert (x.name, x.color, x.camera) == ("x", "/data/x/rgb.jpg", None)
    # discover_captures reads a manifest too; --camera fills the empty camera cells.
    assert discover_captures(sub / "runs.csv", camera="c.json")[2].camera == "c.json"


def test_jsonl_manifest_with_names(tmp_path):
    rows = [{"color": "a/color.png", "depth": "a/depth.png", "camera": "a/k.yaml",
             "name": "scene_b"},
            {"color": "b.png", "depth": "b_d.png", "camera": "k.json", "name": "scene_a"}]
    path = tmp_path / "m.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in rows) + "\n\n")
    first, second = read_manifest(path)
    assert (first.name, second.name) == ("scene_a", "scene_b")
    assert second.camera == str(tmp_path.resolve() / "a" / "k.yaml")


@pytest.mark.parametrize("text, message", [
    ("color,depth,camera\na.png,,k.json\n", r"m.csv line 2: the 'depth' path is missing"),
    ("color,camera\na.png,k.json\n", r"m.csv line 1: the header must name.*color, camera"),
    ("color,depth,camera,weight\na.png,b.png,k.json,2\n", r"line 2: unknown column.*weight"),
    ("color,depth,camera\na.png,b.png,k.json,extra\n", r"line 2: more cells than the header"),
    ("color,depth,camera\nx/color.png,x/depth.png,k\ny/x.png,y/d.png,k\n",
     r"two captures are named 'x' \(line 2 and line 3\).*'name' column"),
    ("color,depth,camera\n", r"lists no capture"),
    ("color,depth,name\na.png,b.png,.hidden\n", r"line 2: capture name '.hidden'"),
    ("color,depth,name\na.png,b.png,batch.json\n", r"line 2: capture name 'batch.json'"),
])
def test_bad_csv_rows_name_the_file_and_line(tmp_path, text, message):
    (tmp_path / "m.csv").write_text(text)
    with pytest.raises(InputFileError, match=message):
        read_manifest(tmp_path / "m.csv")


@pytest.mark.parametrize("lines, message", [
    (['{"color": "a.png", "depth": "b.png"}', '{"color": "c.png", '],
     r"m.jsonl line 2: not valid JSON"),
    (['["a.png", "b.png"]'], r"line 1: expected a JSON object.*got list"),
    (['{"color": "a.png", "depth": 3}'], r"line 1: 'depth' must be a path string"),
])
def test_bad_jsonl_rows_name_the_file_and_line(tmp_path, lines, message):
    (tmp_path / "m.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(InputFileError, match=message):
        read_manifest(tmp_path / "m.jsonl")


def test_default_capture_names():
    assert default_capture_name("runs/0001_color.png") == "0001"
    assert default_capture_name("runs/kitchen/colour.jpg") == "kitchen"
    assert default_capture_name("runs/frame12.png") == "frame12"
