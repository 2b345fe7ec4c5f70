"""MCAP export read back with the ``mcap`` package's own reader."""

from __future__ import annotations

import json
import math
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

import encircle
from encircle.errors import EncoderUnavailableError, ValidationError
from encircle.export import to_mcap


@pytest.fixture(scope="module")
def reader() -> Any:
    return pytest.importorskip("mcap.reader", reason="mcap is not installed (encircle[mcap])")


@pytest.fixture(scope="module")
def egp_ep() -> encircle.Episode:
    return encircle.simulate(encircle.Scenario.paper(), "egp-tmpc", "widest-gap", seed=0)


@pytest.fixture(scope="module")
def dc_ep() -> encircle.Episode:
    return encircle.simulate(
        encircle.Scenario.paper(), "direct-charge", "straight", seed=0, max_steps=30
    )


class Read:
    """Every message of a file, decoded, per topic, in log-time order."""

    def __init__(self, reader: Any, path: Path) -> None:
        self.messages: dict[str, list[tuple[int, int, dict[str, Any]]]] = defaultdict(list)
        self.schemas: dict[str, tuple[str, str, dict[str, Any]]] = {}
        with path.open("rb") as fh:
            r = reader.make_reader(fh)
            summary = r.get_summary()
            self.statistics = summary.statistics
            self.metadata = {m.name: m.metadata for m in r.iter_metadata()}
            for schema, channel, msg in r.iter_messages(log_time_order=True):
                assert channel.message_encoding == "json"
                self.schemas[channel.topic] = (
                    schema.name,
                    schema.encoding,
                    json.loads(schema.data.decode("utf-8")),
                )
                self.messages[channel.topic].append(
                    (msg.log_time, msg.sequence, json.loads(msg.data.decode("utf-8")))
                )


@pytest.fixture(scope="module")
def egp_file(
    reader: Any, egp_ep: encircle.Episode, tmp_path_factory: pytest.TempPathFactory
) -> Path:
    path = to_mcap(egp_ep, tmp_path_factory.mktemp("mcap") / "sub" / "egp.mcap")
    print(
        f"MCAP of a paper-length egp-tmpc episode ({egp_ep.steps} steps): "
        f"{path.stat().st_size} bytes"
    )
    return path


@pytest.fixture(scope="module")
def egp_read(reader: Any, egp_file: Path) -> Read:
    return Read(reader, egp_file)


ALL_TOPICS = {
    "/pursuers",
    "/evader",
    "/tf",
    "/markers/agents",
    "/markers/hull",
    "/markers/guardians",
    "/markers/sectors",
    "/markers/capture",
    "/metrics",
}


def test_every_step_on_every_topic(egp_read: Read, egp_ep: encircle.Episode) -> None:
    T = egp_ep.steps
    assert set(egp_read.messages) == ALL_TOPICS
    want = [(t * 1_000_000_000, t) for t in range(T + 1)]  # dt = 1 s
    for topic, msgs in egp_read.messages.items():
        assert [(lt, seq) for lt, seq, _ in msgs] == want, topic
        stamps = [
            (m["timestamp"]["sec"], m["timestamp"]["nsec"]) for _, _, m in msgs if "timestamp" in m
        ]
        if stamps:
            assert stamps == [(t, 0) for t in range(T + 1)]
    assert egp_read.statistics.message_count == len(ALL_TOPICS) * (T + 1)
    meta = egp_read.metadata["encircle.episode"]
    assert meta["strategy"] == "egp-tmpc" and meta["steps"] == str(T)
    assert meta["dt_seconds"] == "1.0"


def test_poses_equal_the_episode(egp_read: Read, egp_ep: encircle.Episode) -> None:
    for t, (_, _, msg) in enumerate(egp_read.messages["/pursuers"]):
        assert msg["frame_id"] == "world"
        got = np.array([[p["position"]["x"], p["position"]["y"]] for p in msg["poses"]])
        assert np.array_equal(got, egp_ep.pursuers[t])  # JSON floats round-trip exactly
        assert all(p["position"]["z"] == 0.0 for p in msg["poses"])
    for t, (_, _, msg) in enumerate(egp_read.messages["/evader"]):
        pos = msg["pose"]["position"]
        assert (pos["x"], pos["y"]) == tuple(egp_ep.evader[t])
    for t, (_, _, msg) in enumerate(egp_read.messages["/tf"]):
        assert (msg["parent_frame_id"], msg["child_frame_id"]) == ("world", "evader")
        tr = msg["translation"]
        assert (tr["x"], tr["y"]) == tuple(egp_ep.evader[t])


def test_orientations_point_along_the_inputs(egp_read: Read, egp_ep: encircle.Episode) -> None:
    # scipy rotates the body x axis by the written quaternion: it must be the input heading
    for t in (0, 17, egp_ep.steps - 1):
        poses = egp_read.messages["/pursuers"][t][2]["poses"]
        for i, p in enumerate(poses):
            q = p["orientation"]
            heading = Rotation.from_quat([q["x"], q["y"], q["z"], q["w"]]).apply([1.0, 0, 0])
            u = egp_ep.pursuer_inputs[t, i]
            assert np.allclose(heading[:2], u / np.linalg.norm(u), atol=1e-12)
            assert abs(heading[2]) < 1e-12


def test_markers_show_hull_sectors_and_capture_circle(
    egp_read: Read, egp_ep: encircle.Episode
) -> None:
    T = egp_ep.steps
    for t in (0, 30, T):
        ent = egp_read.messages["/markers/hull"][t][2]["entities"][0]
        assert ent["frame_id"] == "world" and ent["lines"][0]["type"] == 1  # LINE_LOOP
        drawn = {(p["x"], p["y"]) for p in ent["lines"][0]["points"]}
        pts = egp_ep.pursuers[t]
        assert drawn == {tuple(pts[v]) for v in ConvexHull(pts).vertices}
        guard = egp_read.messages["/markers/guardians"][t][2]["entities"][0]["lines"][0]
        want = [tuple(pts[g]) for g in egp_ep.info["guardians"]]
        assert [(p["x"], p["y"]) for p in guard["points"]] == want
    egp = egp_ep.info["egp"]
    phi = egp["start"] + np.concatenate([[0.0], np.cumsum(egp["widths"])[:-1]])
    for _, _, msg in egp_read.messages["/markers/sectors"]:
        ent = msg["entities"][0]
        assert ent["frame_id"] == "evader" and ent["frame_locked"] is True
        line = ent["lines"][0]
        assert line["type"] == 2  # LINE_LIST: origin -> far end, one pair per ray
        ends = line["points"][1::2]
        assert all(p["x"] == 0.0 and p["y"] == 0.0 for p in line["points"][0::2])
        got = np.mod([math.atan2(p["y"], p["x"]) for p in ends], 2 * math.pi)
        assert np.allclose(got, np.mod(phi, 2 * math.pi), atol=1e-12)
    r_c = egp_ep.scenario.capture_radius
    for _, _, msg in egp_read.messages["/markers/capture"]:
        ent = msg["entities"][0]
        assert ent["frame_id"] == "evader" and ent["frame_locked"] is True
        radii = [math.hypot(p["x"], p["y"]) for p in ent["lines"][0]["points"]]
        assert len(radii) >= 32 and np.allclose(radii, r_c, rtol=1e-12)
    first = egp_read.messages["/markers/agents"][0][2]["entities"]
    assert [e["id"] for e in first] == ["agents", "inputs"]
    assert len(first[0]["spheres"]) == egp_ep.pursuers.shape[1] + 1
    assert len(first[1]["arrows"]) == egp_ep.pursuers.shape[1] + 1
    assert egp_read.messages["/markers/agents"][T][2]["entities"][1]["arrows"] == []


def test_metrics_equal_the_episode(egp_read: Read, egp_ep: encircle.Episode) -> None:
    msgs = [m for _, _, m in egp_read.messages["/metrics"]]
    assert [m["step"] for m in msgs] == list(range(egp_ep.steps + 1))
    assert np.array_equal([m["hull_margin"] for m in msgs], egp_ep.hull_margin)
    assert np.array_equal([m["nearest_distance"] for m in msgs], egp_ep.nearest_distance)
    assert [m["encircled"] for m in msgs] == [bool(v) for v in egp_ep.encircled]
    cap = egp_ep.capture_step
    assert cap is not None
    assert [m["captured"] for m in msgs] == [t >= cap for t in range(egp_ep.steps + 1)]


#: Field names of Foxglove's schemas, from its schema reference documentation.
FOXGLOVE_FIELDS = {
    "foxglove.PosesInFrame": {"timestamp", "frame_id", "poses"},
    "foxglove.PoseInFrame": {"timestamp", "frame_id", "pose"},
    "foxglove.FrameTransform": {
        "timestamp",
        "parent_frame_id",
        "child_frame_id",
        "translation",
        "rotation",
    },
    "foxglove.SceneUpdate": {"deletions", "entities"},
}
SCENE_ENTITY_FIELDS = {
    "timestamp",
    "frame_id",
    "id",
    "lifetime",
    "frame_locked",
    "metadata",
    "arrows",
    "cubes",
    "spheres",
    "cylinders",
    "lines",
    "triangles",
    "texts",
    "models",
}


def test_schemas_are_foxglove_json_schemas(egp_read: Read) -> None:
    names = set()
    for _topic, (name, encoding, schema) in egp_read.schemas.items():
        assert encoding == "jsonschema" and schema["title"] == name
        names.add(name)
        if name in FOXGLOVE_FIELDS:
            assert set(schema["properties"]) == FOXGLOVE_FIELDS[name]
    assert names == set(FOXGLOVE_FIELDS) | {"encircle.Metrics"}
    entity = egp_read.schemas["/markers/hull"][2]["properties"]["entities"]["items"]
    assert entity["title"] == "foxglove.SceneEntity"
    assert set(entity["properties"]) == SCENE_ENTITY_FIELDS
    line = entity["properties"]["lines"]["items"]
    assert [(v["title"], v["const"]) for v in line["properties"]["type"]["oneOf"]] == [
        ("LINE_STRIP", 0),
        ("LINE_LOOP", 1),
        ("LINE_LIST", 2),
    ]


def test_messages_validate_against_their_schemas(egp_read: Read) -> None:
    jsonschema = pytest.importorskip("jsonschema", reason="jsonschema is not installed")
    for topic, msgs in egp_read.messages.items():
        validator = jsonschema.Draft7Validator(egp_read.schemas[topic][2])
        for _, _, msg in msgs[:: max(1, len(msgs) // 5)]:
            validator.validate(msg)
        entities = [e for _, _, m in msgs[:1] for e in m.get("entities", [])]
        # every SceneEntity carries every field Foxglove documents
        assert all(set(e) == SCENE_ENTITY_FIELDS for e in entities)


def test_episode_without_egp_has_no_sector_topics(
    reader: Any, dc_ep: encircle.Episode, tmp_path: Path
) -> None:
    read = Read(reader, to_mcap(dc_ep, tmp_path / "dc.mcap"))
    assert set(read.messages) == ALL_TOPICS - {"/markers/guardians", "/markers/sectors"}
    assert all(len(m) == dc_ep.steps + 1 for m in read.messages.values())


def test_same_episode_same_bytes(
    reader: Any, egp_ep: encircle.Episode, egp_file: Path, tmp_path: Path
) -> None:
    again = to_mcap(egp_ep, tmp_path / "again.mcap")
    assert again.read_bytes() == egp_file.read_bytes()


def test_not_an_episode() -> None:
    with pytest.raises(ValidationError, match="episode must be an Episode, got str"):
        to_mcap("ep.npz", "out.mcap")


def test_missing_package_names_the_extra(
    egp_ep: encircle.Episode, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "mcap", None)
    monkeypatch.setitem(sys.modules, "mcap.writer", None)
    with pytest.raises(EncoderUnavailableError, match=r'pip install "encircle\[mcap\]"'):
        to_mcap(egp_ep, tmp_path / "x.mcap")
    assert not (tmp_path / "x.mcap").exists()
