"""Render profiles: ``full`` renders the model as it is; ``light`` makes software OpenGL fast enough for 20 Hz.

Light profile (see ../shared/docs/notes-sim.md for the measurements behind it):
- every purely visual mesh is decimated once (``fast-simplification``: vertices welded, then the strongest of
  90 / 80 / 60 % reduction whose bounding box stays within 5 mm of the original) and cached as ``.npz`` files
  under ``cache_dir`` (default ``<tmp>/hommi-sim-cache``); collision meshes are untouched, so physics is identical;
- no MSAA, no shadows, no reflections, no skybox, no fog/haze;
- infinite floor planes are hidden from the cameras (group 3; they still collide) and drawn instead by a purely
  visual 40 x 40 m box with the same material: Mesa's software rasteriser spends most of a frame on MuJoCo's
  infinite-plane grid (measured: 512x512 RGB 14.7 -> 4.6 ms, 224x224 6.6 -> 2.7 ms, depth 6.6 -> 3.2 ms);
- 2D textures are sampled bilinearly from the nearest mipmap level (``GL_LINEAR_MIPMAP_NEAREST``) instead of
  MuJoCo's trilinear filter (``bilinear_textures``, set by ``cameras.CameraRenderer`` after MuJoCo's texture
  upload). On llvmpipe textured fragments are most of the floor's cost: the laundry head frame (512x512 RGB +
  depth) costs ~20 ms of CPU, ~7 ms of it the textured floor (an untextured floor costs ~0.6 ms), whatever the
  texture's size (512, 128, 64 texels: same cost), channels, the specular term or the draw order; the bilinear
  filter takes ~3.5 ms off it. It changes pixels only where the trilinear filter blends two mipmap levels: mean
  |RGB difference| 0.13-0.19 / 255, 0.2 % of pixels by more than 8, depth identical (the numbers and the variants
  that were measured: services/sim/README.md, "Rendering cost of the floor").

Decimated vertices are given back in the mesh asset's own frame (MuJoCo re-centres meshes at compile time; the
compiled vertices are mapped back through ``mesh_quat``/``mesh_pos``), so geoms keep their poses untouched.
"""

from __future__ import annotations

import hashlib
import importlib.util
import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np

from common.errors import ModelError

Profile = Literal["light", "full"]
Floor = Literal["textured", "plain"]
log = logging.getLogger("hommi.sim.render")

_ALGO = "weld6-agg7-border-v1"
_MIN_FACES = 200
_REDUCTIONS = (0.9, 0.8, 0.6)
_MAX_BOX_ERROR_M = 0.005
_MEMO: dict[str, tuple[np.ndarray, np.ndarray, int]] = {}


@dataclass(frozen=True)
class DecimationReport:
    meshes: int
    faces_before: int
    faces_after: int
    cache_hits: int


def scene_flags(profile: Profile) -> dict[mujoco.mjtRndFlag, bool]:
    """``mjvScene`` render flags of a profile (applied to each renderer's scene)."""
    if profile == "full":
        return {}
    off = (
        mujoco.mjtRndFlag.mjRND_SHADOW,
        mujoco.mjtRndFlag.mjRND_REFLECTION,
        mujoco.mjtRndFlag.mjRND_SKYBOX,
        mujoco.mjtRndFlag.mjRND_FOG,
        mujoco.mjtRndFlag.mjRND_HAZE,
    )
    return dict.fromkeys(off, False)


def bilinear_textures(profile: Profile) -> bool:
    """Whether the profile samples 2D textures bilinearly from the nearest mipmap level (light) instead of
    MuJoCo's trilinear filter (full, as modelled)."""
    return profile == "light"


def apply_render_profile(
    spec: mujoco.MjSpec, profile: Profile, cache_dir: str | None = None, floor: Floor = "textured"
) -> DecimationReport:
    """Edit ``spec`` for the profile (before compiling). ``floor`` (light profile only): ``textured`` draws each
    floor plane's box with the plane's material; ``plain`` with one colour, the mean of its texture (see
    ``_plain_floor_material``)."""
    if profile == "full":
        if floor != "textured":
            raise ValueError(f"floor {floor!r} needs the light profile (the full profile renders the model as is)")
        return DecimationReport(0, 0, 0, 0)
    spec.visual.quality.offsamples = 0
    for light in spec.lights:
        light.castshadow = False
    for mat in spec.materials:
        mat.reflectance = 0.0
    _replace_floor_visual(spec, floor)
    return decimate_visual_meshes(spec, _cache_path(cache_dir))


_FLOOR_VISUAL_HALF = 20.0
_HIDDEN_GROUP = 3


def _replace_floor_visual(spec: mujoco.MjSpec, floor: Floor = "textured") -> None:
    """Hide world planes from rendering and draw each as a thin visual box (top face at the plane)."""
    for g in list(spec.worldbody.geoms):
        if g.type != mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        half_x = g.size[0] if g.size[0] > 0 else _FLOOR_VISUAL_HALF
        half_y = g.size[1] if g.size[1] > 0 else _FLOOR_VISUAL_HALF
        v = spec.worldbody.add_geom()
        v.name = f"{g.name or 'plane'}_visual"
        v.type = mujoco.mjtGeom.mjGEOM_BOX
        v.size = np.array([half_x, half_y, 0.005])
        v.pos = np.asarray(g.pos) - np.array([0.0, 0.0, 0.005])
        v.quat = np.asarray(g.quat)
        v.material = g.material if floor == "textured" else _plain_floor_material(spec, g.material)
        v.rgba = np.asarray(g.rgba)
        v.contype = 0
        v.conaffinity = 0
        v.group = 0
        g.group = _HIDDEN_GROUP


def _plain_floor_material(spec: mujoco.MjSpec, name: str) -> str:
    """A copy of material ``name`` without its texture, coloured with the texture's mean colour (times the
    material's rgba). Only a builtin checker texture is supported (the model's floor: the mean of its two
    colours; its marks, thin lines, are left out); anything else raises."""
    mat = spec.material(name) if name else None
    if mat is None:
        raise ModelError(f"floor 'plain': the floor plane has no material ({name!r}) to take the colour of")
    tex_name = mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB]
    tex = spec.texture(tex_name) if tex_name else None
    if tex is None or tex.builtin != mujoco.mjtBuiltin.mjBUILTIN_CHECKER:
        raise ModelError(f"floor 'plain' needs the floor material {name!r} textured with a builtin checker")
    plain = spec.add_material()
    plain.name = f"{name}_plain"
    rgb = (np.asarray(tex.rgb1) + np.asarray(tex.rgb2)) / 2.0 * np.asarray(mat.rgba)[:3]
    plain.rgba = np.array([*rgb, mat.rgba[3]])
    plain.specular = mat.specular
    plain.shininess = mat.shininess
    plain.emission = mat.emission
    return plain.name


def _cache_path(cache_dir: str | None) -> Path:
    p = Path(cache_dir) if cache_dir else Path(tempfile.gettempdir()) / "hommi-sim-cache"
    shared = Path(__file__).resolve().parents[3] / "shared"
    if p.resolve().is_relative_to(shared.resolve()):
        raise ValueError(f"cache_dir {str(p)!r} is inside {str(shared)!r}, which is read-only for this project")
    return p


def _visual_meshes(spec: mujoco.MjSpec) -> dict[str, list[mujoco.MjsGeom]]:
    """Mesh name -> the purely visual geoms (no contacts) that draw it."""
    out: dict[str, list[mujoco.MjsGeom]] = {}
    for g in spec.geoms:
        if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.contype == 0 and g.conaffinity == 0 and g.meshname:
            out.setdefault(g.meshname, []).append(g)
    return out


def _mesh_file(spec: mujoco.MjSpec, mesh: mujoco.MjsMesh) -> Path:
    f = Path(mesh.file)
    if f.is_absolute():
        return f
    return Path(spec.modelfiledir or ".") / (spec.meshdir or "") / f


def _key(path: Path, scale: np.ndarray) -> str:
    st = path.stat()
    h = hashlib.sha1()
    h.update(f"{_ALGO}|{path.resolve()}|{st.st_size}|{st.st_mtime_ns}|{np.round(scale, 9).tolist()}".encode())
    return h.hexdigest()[:20]


def decimate_visual_meshes(spec: mujoco.MjSpec, cache: Path) -> DecimationReport:
    """Point every visual geom at a decimated copy of its mesh (``lite/<name>``)."""
    users = _visual_meshes(spec)
    todo: dict[str, tuple[mujoco.MjsMesh, Path, str]] = {}
    for name in users:
        mesh = spec.mesh(name)
        if mesh is None or not mesh.file or np.any(mesh.refpos) or np.any(mesh.refquat != [1, 0, 0, 0]):
            continue
        path = _mesh_file(spec, mesh)
        if path.is_file():
            todo[name] = (mesh, path, _key(path, np.asarray(mesh.scale)))
    loaded: dict[str, tuple[np.ndarray, np.ndarray, int]] = {}
    hits = 0
    for name, (_, _, key) in todo.items():
        got = _MEMO.get(key) or _load(cache / f"{key}.npz")
        if got is not None:
            loaded[name] = got
            _MEMO[key] = got
            hits += 1
    missing = {n: t for n, t in todo.items() if n not in loaded}
    if missing and importlib.util.find_spec("fast_simplification") is None:
        log.warning(
            "fast-simplification is not installed: visual meshes stay at full detail",
            extra={"meshes": len(missing), "fix": "pip install fast-simplification==0.2.0"},
        )
        missing = {}
    if missing:
        for name, got in _decimate_from_source(spec, {n: t[0] for n, t in missing.items()}).items():
            key = missing[name][2]
            loaded[name] = got
            _MEMO[key] = got
            _store(cache / f"{key}.npz", *got)
    before = after = 0
    for name, (v, f, n_before) in loaded.items():
        new = spec.add_mesh()
        new.name = f"lite/{name}"
        new.uservert = v.ravel().tolist()
        new.userface = f.ravel().tolist()
        for g in users[name]:
            g.meshname = new.name
        after += len(f)
        before += n_before
    return DecimationReport(len(loaded), before, after, hits)


def _decimate_from_source(
    spec: mujoco.MjSpec, meshes: dict[str, mujoco.MjsMesh]
) -> dict[str, tuple[np.ndarray, np.ndarray, int]]:
    """Compile the meshes alone (fast), then decimate each in its asset frame."""
    tmp = mujoco.MjSpec()
    for name, mesh in meshes.items():
        m = tmp.add_mesh()
        m.name = name
        m.file = str(_mesh_file(spec, mesh))
        m.scale = np.asarray(mesh.scale)
        m.inertia = mesh.inertia
    model = tmp.compile()
    out = {}
    for i in range(model.nmesh):
        name = model.mesh(i).name
        va, vn = model.mesh_vertadr[i], model.mesh_vertnum[i]
        fa, fn = model.mesh_faceadr[i], model.mesh_facenum[i]
        v = model.mesh_vert[va : va + vn].astype(np.float64)
        f = model.mesh_face[fa : fa + fn].astype(np.int64)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, model.mesh_quat[i])
        v = v @ R.reshape(3, 3).T + model.mesh_pos[i]  # back to the asset's frame
        best_v, best_f = decimate_mesh(v, f)
        out[name] = (best_v.astype(np.float32), best_f.astype(np.int32), int(fn))
    return out


def decimate_mesh(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weld vertices (1 um), then the strongest of 90 / 80 / 60 % reduction whose bounding box stays within
    5 mm of the original; meshes of at most 200 faces stay as they are. Returns (vertices, faces) with unused
    vertices removed. Also builds the in-repo RB-Y1M model (``tools/slim_rby1m.py``)."""
    import fast_simplification

    u, inv = np.unique(np.asarray(v, dtype=np.float64).round(6), axis=0, return_inverse=True)
    fw = inv.reshape(-1)[np.asarray(f, dtype=np.int64)]
    fw = fw[(fw[:, 0] != fw[:, 1]) & (fw[:, 1] != fw[:, 2]) & (fw[:, 0] != fw[:, 2])]
    best_v, best_f = u, fw
    if len(fw) > _MIN_FACES:
        for r in _REDUCTIONS:
            v2, f2 = fast_simplification.simplify(u, fw, target_reduction=r, agg=7, preserve_border=True)
            if len(f2) and _box_error(u, v2, f2) < _MAX_BOX_ERROR_M:
                best_v, best_f = v2, f2
                break
    used, remap = np.unique(best_f, return_inverse=True)
    return best_v[used], remap.reshape(-1, 3)


def _box_error(ref: np.ndarray, v: np.ndarray, f: np.ndarray) -> float:
    used = v[np.unique(f)]
    return float(max(np.abs(used.min(0) - ref.min(0)).max(), np.abs(used.max(0) - ref.max(0)).max()))


def _load(path: Path) -> tuple[np.ndarray, np.ndarray, int] | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            return z["vert"].astype(np.float32), z["face"].astype(np.int32), int(z["faces_before"])
    except (OSError, KeyError, ValueError):
        return None


def _store(path: Path, v: np.ndarray, f: np.ndarray, faces_before: int) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, vert=v, face=f, faces_before=np.int64(faces_before))
        os.replace(tmp, path)
    except OSError as e:  # a cache is an optimisation: never fail the sim for it
        log.warning("mesh cache not writable", extra={"path": str(path), "error": str(e)})
