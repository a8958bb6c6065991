"""Build the in-repo RB-Y1M model (``models/rby1m/``) from the upstream folder (``../shared/models/rby1m/``).

    python -m tools.slim_rby1m --src ../shared/models/rby1m --dst models/rby1m

What changes (also written to ``models/rby1m/README.md``):
- collision geoms (class ``collision``) collide with the convex hull of their mesh (MuJoCo always does), so each
  collision mesh is replaced by exactly that hull (vertices in the asset's frame, 1 um precision): contacts are
  those of the upstream model. A mesh that both a visual and a collision geom use gets a separate ``<name>_hull``
  mesh for the collision geom;
- visual meshes are decimated once with ``services.sim.render_profile.decimate_mesh`` (the light profile's own
  algorithm: 90 / 80 / 60 % reduction, bounding box within 5 mm);
- the left gripper's fingers mirror the right gripper's (``LEFT_FINGER_FIX``: upstream, both left fingers slide to
  the same side, so the left gripper cannot close on anything);
- meshes no geom uses (declared but unreferenced upstream) are dropped, and so are the unused per-link XML and
  ``.mtl`` files; ``LICENSE``, ``NOTICE`` and ``model_v1.2.xml`` are copied verbatim.
"""

from __future__ import annotations

import argparse
import re
import shutil
from pathlib import Path

import fast_simplification
import mujoco
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from services.sim.render_profile import decimate_mesh

ENTRY = "model_v1.2.xml"
BODY = "rby1_v1.2.xml"
VERBATIM = ("LICENSE", "NOTICE", ENTRY, "assets/materials.xml")
_MESH_LINE = re.compile(r'^\s*<mesh file="(?P<file>[^"]+)\.obj"\s*/>\s*$')
_GEOM = re.compile(r"<geom\b[^>]*>")
#: Upstream bug: the left gripper's second finger lacks the half turn about z that the right one's has, so both
#: left fingers slide to the same side (+x) and the left gripper cannot hold anything. Mirror the right gripper.
LEFT_FINGER_FIX = (
    ('<body name="ee_finger_l1" pos="-0.003 0 -0.2001" >', '<body name="ee_finger_l1" pos="0.003 0 -0.2001">'),
    (
        '<body name="ee_finger_l2" pos="0.003 0 -0.2001" >',
        '<body name="ee_finger_l2" pos="-0.003 0 -0.2001" quat="0 0 0 1">',
    ),
)
#: Collision hulls with more faces are simplified, as long as they stay this close to the exact hull.
HULL_MIN_FACES = 64
HULL_REDUCTIONS = (0.95, 0.9, 0.8, 0.6, 0.4)
MAX_HULL_ERROR_M = 0.002


def _usage(src: Path) -> dict[str, set[str]]:
    """Mesh name -> {'visual', 'collision'} from the compiled upstream spec."""
    spec = mujoco.MjSpec.from_file(str(src / ENTRY))
    out: dict[str, set[str]] = {m.name: set() for m in spec.meshes}
    for g in spec.geoms:
        if g.type == mujoco.mjtGeom.mjGEOM_MESH:
            out[g.meshname].add("visual" if g.contype == 0 and g.conaffinity == 0 else "collision")
    return out


def _load_vertices(files: dict[str, Path]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(vertices in the asset's frame, faces) of each OBJ, parsed by MuJoCo itself."""
    tmp = mujoco.MjSpec()
    for name, f in files.items():
        m = tmp.add_mesh()
        m.name = name
        m.file = str(f)
    model = tmp.compile()
    out = {}
    for i in range(model.nmesh):
        va, vn = model.mesh_vertadr[i], model.mesh_vertnum[i]
        fa, fn = model.mesh_faceadr[i], model.mesh_facenum[i]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, model.mesh_quat[i])
        v = model.mesh_vert[va : va + vn].astype(np.float64) @ R.reshape(3, 3).T + model.mesh_pos[i]
        out[model.mesh(i).name] = (v, model.mesh_face[fa : fa + fn].astype(np.int64))
    return out


def simplified_hull(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The convex hull of ``v``, simplified while it stays within ``MAX_HULL_ERROR_M`` of the exact hull both
    ways (exact-hull points outside it, and its points outside the exact hull). Returns (v, f, error in m)."""
    exact = ConvexHull(v)
    hv, hf = _oriented(v, exact)
    best = (hv, hf, 0.0)
    if len(hf) <= HULL_MIN_FACES:
        return best
    for r in HULL_REDUCTIONS:
        v2, _ = fast_simplification.simplify(hv, hf, target_reduction=r)
        if len(v2) < 4:
            continue
        try:
            h2 = ConvexHull(v2)
        except QhullError:
            continue
        err = max(_outside(h2, hv), _outside(exact, v2))
        if err <= MAX_HULL_ERROR_M:
            sv, sf = _oriented(v2, h2)
            return sv, sf, err
    return best


def _outside(h: ConvexHull, p: np.ndarray) -> float:
    """Largest distance of a point of ``p`` outside hull ``h`` (0 if all inside)."""
    d = p @ h.equations[:, :3].T + h.equations[:, 3]
    return float(max(0.0, d.max()))


def _oriented(v: np.ndarray, h: ConvexHull) -> tuple[np.ndarray, np.ndarray]:
    used, remap = np.unique(h.simplices, return_inverse=True)
    hv, hf = v[used], remap.reshape(-1, 3)
    c = hv.mean(axis=0)
    n = np.cross(hv[hf[:, 1]] - hv[hf[:, 0]], hv[hf[:, 2]] - hv[hf[:, 0]])
    flip = np.einsum("ij,ij->i", n, hv[hf[:, 0]] - c) < 0
    hf[flip] = hf[flip][:, [0, 2, 1]]
    return hv, hf


def write_obj(path: Path, v: np.ndarray, f: np.ndarray, digits: int) -> None:
    fmt = f"v %.{digits}f %.{digits}f %.{digits}f"
    lines = [fmt % tuple(p) for p in v] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")


def build(src: Path, dst: Path) -> dict[str, int]:
    use = _usage(src)
    readme = (dst / "README.md").read_text() if (dst / "README.md").is_file() else None  # hand-written: kept
    if dst.exists():
        shutil.rmtree(dst)
    (dst / "assets").mkdir(parents=True)
    for rel in VERBATIM:
        shutil.copy2(src / rel, dst / rel)
    if readme is not None:
        (dst / "README.md").write_text(readme)
    dual = {n for n, u in use.items() if u == {"visual", "collision"}}
    files = {n: p for n, p in _mesh_files(src).items() if use.get(n)}
    geometry = _load_vertices(files)
    stats = {
        "meshes_in": len(use),
        "meshes_out": 0,
        "visual_faces_in": 0,
        "visual_faces_out": 0,
        "hull_faces": 0,
        "hull_error_max_um": 0,
    }
    empty = []
    for asset_dir in sorted(p for p in (src / "assets").iterdir() if p.is_dir()):
        lines = []
        out_dir = dst / "assets" / asset_dir.name
        out_dir.mkdir()
        for line in (asset_dir / "assets.xml").read_text().splitlines():
            m = _MESH_LINE.match(line)
            if m is None:
                if "<mesh" not in line:
                    lines.append(line)
                continue
            name = m["file"]
            if not use.get(name):
                continue  # unused upstream
            v, f = geometry[name]
            if "visual" in use[name]:
                dv, df = decimate_mesh(v, f)
                write_obj(out_dir / f"{name}.obj", dv, df, digits=5)
                lines.append(f'    <mesh file="{name}.obj"/>')
                stats["visual_faces_in"] += len(f)
                stats["visual_faces_out"] += len(df)
                stats["meshes_out"] += 1
            if "collision" in use[name]:
                hull = f"{name}_hull" if name in dual else name
                hv, hf, err = simplified_hull(v)
                stats["hull_error_max_um"] = max(stats["hull_error_max_um"], round(err * 1e6))
                write_obj(out_dir / f"{hull}.obj", hv, hf, digits=6)
                lines.append(f'    <mesh file="{hull}.obj"/>')
                stats["hull_faces"] += len(hf)
                stats["meshes_out"] += 1
        if any("<mesh" in line for line in lines):
            (out_dir / "assets.xml").write_text("\n".join(lines) + "\n")
        else:  # nothing used (the wheels are cylinders): MuJoCo refuses an empty include
            out_dir.rmdir()
            empty.append(asset_dir.name)
    body = (src / BODY).read_text()
    for name in empty:
        body = re.sub(rf'\s*<include file="\./assets/{re.escape(name)}/assets\.xml"\s*/>', "", body)

    def repoint(m: re.Match[str]) -> str:
        tag = m.group(0)
        mesh = re.search(r'mesh="([^"]+)"', tag)
        if mesh and 'class="collision"' in tag and mesh.group(1) in dual:
            return tag.replace(f'mesh="{mesh.group(1)}"', f'mesh="{mesh.group(1)}_hull"')
        return tag

    body = _GEOM.sub(repoint, body)
    for old, new in LEFT_FINGER_FIX:
        if body.count(old) != 1:
            raise SystemExit(f"{BODY}: expected one {old!r}")
        body = body.replace(old, new)
    (dst / BODY).write_text(body)
    return stats


def _mesh_files(src: Path) -> dict[str, Path]:
    out = {}
    for xml in sorted((src / "assets").glob("*/assets.xml")):
        for line in xml.read_text().splitlines():
            m = _MESH_LINE.match(line)
            if m is not None:
                out[m["file"]] = xml.parent / f"{m['file']}.obj"
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m tools.slim_rby1m", description=__doc__.split("\n\n")[0])
    ap.add_argument("--src", type=Path, default=Path("../shared/models/rby1m"))
    ap.add_argument("--dst", type=Path, default=Path("models/rby1m"))
    args = ap.parse_args(argv)
    print(build(args.src, args.dst))


if __name__ == "__main__":
    main()
