"""The WebXR bridge's message schema, static file whitelist, arm geometry and certificates."""

from __future__ import annotations

import json
import os
import shutil
import ssl
import struct
import subprocess
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

os.environ.setdefault("MUJOCO_GL", "egl")

from teleograsp.core.errors import InvalidInputError  # noqa: E402
from teleograsp.core.transforms import R_to_quat_wxyz  # noqa: E402
from webteleop.xr import files, messages, protocol  # noqa: E402


def test_parse_accepts_every_documented_type():
    ok = [
        {"type": "hello", "client": "quest", "token": "abc", "protocol": 1},
        {"type": "auth", "token": "abc"},
        {"type": "take_control"}, {"type": "release_control"},
        {"type": "pose", "seq": 3, "position": [0.3, 0.0, 0.2], "wxyz": [0, 1, 0, 0]},
        {"type": "gripper", "closed": True}, {"type": "live", "on": False},
        {"type": "follow_mode", "mode": "position"},
        *({"type": "action", "name": n} for n in protocol.ACTIONS),
        {"type": "select", "index": None}, {"type": "select", "index": 2},
        {"type": "save", "label": "mug"}, {"type": "ping", "t": 12.5},
    ]
    for m in ok:
        msg = protocol.parse(json.dumps(m))
        assert msg.type == m["type"]
    assert set(protocol.CLIENT_SCHEMA) == {m["type"] for m in ok}


def test_pose_quaternion_is_normalised():
    msg = protocol.parse(json.dumps({"type": "pose", "seq": 0, "position": [0, 0, 0],
                                     "wxyz": [0, 1.2, 0, 0]}))
    assert np.allclose(msg.get("wxyz"), [0, 1, 0, 0])


@pytest.mark.parametrize("raw, needle", [
    ("not json", "not valid JSON"),
    ("[1, 2]", "JSON object"),
    ('{"type": "fly"}', "unknown message type"),
    ('{"seq": 1}', "unknown message type"),
    ('{"type": "pose", "seq": 1, "position": [0, 0], "wxyz": [1, 0, 0, 0]}', "pose.position"),
    ('{"type": "pose", "seq": 1, "position": [0, 0, NaN], "wxyz": [1, 0, 0, 0]}', "NaN"),
    ('{"type": "pose", "seq": 1, "position": [0, 0, "a"], "wxyz": [1, 0, 0, 0]}', "finite"),
    ('{"type": "pose", "seq": 1, "position": [0, 0, 0], "wxyz": [0, 0, 0, 0]}', "unit quat"),
    ('{"type": "pose", "seq": -1, "position": [0, 0, 0], "wxyz": [1, 0, 0, 0]}', "seq"),
    ('{"type": "pose", "position": [0, 0, 0], "wxyz": [1, 0, 0, 0]}', "missing field 'seq'"),
    ('{"type": "gripper", "closed": 1}', "true or false"),
    ('{"type": "gripper", "closed": true, "force": 3}', "unknown field"),
    ('{"type": "follow_mode", "mode": "wild"}', "must be one of"),
    ('{"type": "action", "name": "self_destruct"}', "must be one of"),
    ('{"type": "select", "index": true}', "object index"),
    ('{"type": "save", "label": 5}', "string"),
])
def test_parse_rejects_malformed(raw, needle):
    with pytest.raises(InvalidInputError, match=needle):
        protocol.parse(raw)


def test_parse_rejects_oversized_and_binary():
    big = json.dumps({"type": "save", "label": "x" * (protocol.MAX_MESSAGE_BYTES + 10)})
    with pytest.raises(InvalidInputError, match="exceeds the limit"):
        protocol.parse(big)
    with pytest.raises(InvalidInputError, match="binary"):
        protocol.parse(b'{"type": "take_control"}')


@settings(max_examples=200, deadline=None)
@given(st.one_of(st.text(max_size=200), st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=10),
    lambda c: st.lists(c, max_size=5) | st.dictionaries(st.text(max_size=8), c, max_size=5),
    max_leaves=20).map(json.dumps)))
def test_parse_never_raises_anything_but_invalid_input(raw):
    try:
        protocol.parse(raw)
    except InvalidInputError:
        pass


def test_the_page_ships_inside_the_package():
    """The page is served from the package (``webteleop/xr/static``, the top-level ``static/``
    in the source tree), and ``[tool.setuptools.package-data]`` names every file the page
    serves, so a wheel install serves it too."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    from pathlib import Path

    import webteleop.xr

    pkg = Path(webteleop.xr.__file__).resolve().parent
    assert files.STATIC_DIR == pkg / "static"
    repo = Path(__file__).resolve().parent.parent
    assert (pkg / "static").resolve() == (repo / "static").resolve()
    globs = tomllib.loads((repo / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["webteleop.xr"]
    shipped = {p.relative_to(pkg) for g in globs for p in pkg.glob(g)}
    page = [p.relative_to(pkg) for p in (pkg / "static").rglob("*")
            if p.is_file() and "node_modules" not in p.parts
            and files.resolve(str(p.relative_to(pkg / "static"))) is not None]
    assert page and Path("static/index.html") in page
    assert not [p for p in page if p not in shipped]
    for pkg_name, trees in files.VENDOR_TREES.items():
        for tree in trees:  # the vendor builds the page imports are named too
            assert any(g.startswith(f"static/node_modules/{pkg_name}/{tree}/") for g in globs), tree


def test_static_files_whitelist(tmp_path):
    (tmp_path / "index.html").write_text("<html></html>")
    (tmp_path / "js").mkdir()
    (tmp_path / "js" / "app.js").write_text("//")
    (tmp_path / "package.json").write_text("{}")
    (tmp_path / "secret.txt").write_text("no")
    three = tmp_path / "node_modules" / "three"
    (three / "build").mkdir(parents=True)
    (three / "build" / "three.module.js").write_text("//")
    (three / "package.json").write_text("{}")
    assert files.resolve("", tmp_path).path.name == "index.html"
    assert files.resolve("js/app.js?v=1", tmp_path).content_type.startswith("text/javascript")
    assert files.resolve("vendor/three/build/three.module.js", tmp_path) is not None
    for bad in ("package.json", "secret.txt", "../pyproject.toml", "js/../../etc/passwd.js",
                "node_modules/three/build/three.module.js", "vendor/three/package.json",
                "vendor/left-pad/build/x.js", "vendor/three/build/../../../index.html"):
        assert files.resolve(bad, tmp_path) is None, bad
    assert files.vendor_installed(tmp_path)


def test_arm_geometry_matches_kinematics():
    from robots.xarm6.kinematics import XArm6Kinematics
    from webteleop.xr.armview import MESH_MAGIC, ArmGeometry

    arm, kin = ArmGeometry(), XArm6Kinematics()
    blob = arm.mesh_blob()
    assert blob[:4] == MESH_MAGIC
    assert struct.unpack("<I", blob[4:8])[0] == len(arm.names) >= 10
    q = np.array([0.3, -0.4, -0.7, 0.2, 1.0, -0.5])
    poses = arm.poses(q, gripper_closed=False)
    assert poses.shape == (len(arm.names), 7)
    assert np.allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0)
    i6 = arm.names.index("link6_v")
    T6 = kin.T_world_link6(q)
    assert np.linalg.norm(poses[i6, :3] - T6[:3, 3]) < 0.05  # the mesh sits on link6
    closed = arm.poses(q, gripper_closed=True)
    fingers = [i for i, n in enumerate(arm.names) if "finger" in n]
    assert np.abs(closed[fingers, :3] - poses[fingers, :3]).max() > 0.005
    assert np.allclose(closed[:i6 + 1], poses[:i6 + 1])
    with pytest.raises(InvalidInputError):
        arm.poses(np.zeros(5), False)


def test_messages_pose_and_cloud_frame():
    from teleograsp.core.transforms import make_T, rot_z

    T = make_T(rot_z(0.4), [0.1, -0.2, 0.3])
    d = messages.pose_dict(T)
    assert np.allclose(d["position"], [0.1, -0.2, 0.3])
    assert np.allclose(np.abs(d["wxyz"]), np.abs(R_to_quat_wxyz(rot_z(0.4))), atol=1e-6)
    pts = np.random.default_rng(0).normal(size=(7, 3)).astype(np.float32)
    cols = np.arange(21, dtype=np.uint8).reshape(7, 3)
    frame = messages.cloud_frame(pts, cols)
    assert frame[:4] == messages.CLOUD_MAGIC and struct.unpack("<I", frame[4:8])[0] == 7
    assert np.allclose(np.frombuffer(frame[8:8 + 84], "<f4").reshape(7, 3), pts)
    assert np.array_equal(np.frombuffer(frame[92:], np.uint8).reshape(7, 3), cols)
    with pytest.raises(InvalidInputError):
        messages.cloud_frame(pts, cols[:3])


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl CLI")
def test_self_signed_certificate(tmp_path):
    from webteleop import certs

    cert, key = certs.generate_self_signed(tmp_path / "c", ["localhost", "127.0.0.1"])
    ctx = certs.server_context(cert, key)
    assert isinstance(ctx, ssl.SSLContext)
    info = ssl._ssl._test_decode_cert(str(cert))  # noqa: SLF001
    assert ("DNS", "localhost") in info["subjectAltName"]
    assert ("IP Address", "127.0.0.1") in info["subjectAltName"]
    again = certs.generate_self_signed(tmp_path / "c")  # kept, not regenerated
    assert again == (cert, key) and cert.read_bytes() == again[0].read_bytes()
    text = subprocess.run(["openssl", "x509", "-in", str(cert), "-noout", "-text"],
                          capture_output=True, text=True, check=True).stdout
    assert "CA:FALSE" in text and "TLS Web Server Authentication" in text  # a leaf
    not_after = ssl.cert_time_to_seconds(info["notAfter"])
    assert not_after - time.time() < 31 * 86_400  # short-lived
    ca = subprocess.run(["openssl", "x509", "-in", str(tmp_path / "c/ca.pem"), "-noout",
                         "-text"], capture_output=True, text=True, check=True).stdout
    assert "pathlen:0" in ca and "Permitted" in ca and "DNS:localhost" in ca
    ok = subprocess.run(["openssl", "verify", "-CAfile", str(tmp_path / "c/ca.pem"),
                         str(cert)], capture_output=True, text=True, check=False)
    assert ok.returncode == 0, ok.stderr
    # a name outside the constraints cannot be signed by that authority: a leaf for it fails
    bad = subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days",
                          "1", "-subj", "/CN=evil", "-keyout", str(tmp_path / "e.key"),
                          "-out", str(tmp_path / "e.pem"), "-addext",
                          "subjectAltName=DNS:evil.example.com", "-CA",
                          str(tmp_path / "c/ca.pem"), "-CAkey", str(tmp_path / "c/ca-key.pem")],
                         capture_output=True, text=True, check=False)
    if bad.returncode == 0:
        res = subprocess.run(["openssl", "verify", "-CAfile", str(tmp_path / "c/ca.pem"),
                              str(tmp_path / "e.pem")], capture_output=True, text=True,
                             check=False)
        assert res.returncode != 0 and "subtree violation" in res.stdout + res.stderr
    # an old-style self-signed CA:TRUE pair is replaced by a leaf
    old = tmp_path / "old"
    old.mkdir()
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "825",
                    "-subj", "/CN=old", "-keyout", str(old / "key.pem"), "-out",
                    str(old / "cert.pem"), "-addext", "basicConstraints=critical,CA:TRUE"],
                   capture_output=True, check=True)
    new_cert, _ = certs.generate_self_signed(old, ["localhost"])
    assert "CA:FALSE" in subprocess.run(["openssl", "x509", "-in", str(new_cert), "-noout",
                                         "-ext", "basicConstraints"], capture_output=True,
                                        text=True, check=True).stdout
    with pytest.raises(InvalidInputError, match="does not exist"):
        certs.server_context(tmp_path / "none.pem", key)
    (tmp_path / "bad.pem").write_text("junk")
    with pytest.raises(InvalidInputError, match="unusable"):
        certs.server_context(tmp_path / "bad.pem", key)


def test_shared_camera_hands_out_one_capture_while_fresh():
    import threading

    from webteleop.xr.shared_camera import SharedCamera

    class Counting:
        def __init__(self) -> None:
            self.n = 0

        def capture(self):
            self.n += 1
            time.sleep(0.05)
            return self.n

    cam = Counting()
    shared = SharedCamera(cam, max_age=10.0)  # type: ignore[arg-type]
    out: list[int] = []
    threads = [threading.Thread(target=lambda: out.append(shared.capture())) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert out == [1, 1, 1, 1] and cam.n == 1
    stale = SharedCamera(cam, max_age=0.0)  # type: ignore[arg-type]
    assert stale.capture() != stale.capture()
    with pytest.raises(InvalidInputError):
        SharedCamera(cam, max_age=float("nan"))  # type: ignore[arg-type]
