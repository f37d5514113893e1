"""``dribble-import``: a Q table of the original MATLAB implementation as a dribble policy file.

The authors' public repository (``dleottau/Thesis-DRL``) stores its learned tables in ``.mat``
files: ``results.Qok_x``, ``results.Qok_y`` and ``results.Qok_rot`` (one 637 x 17 table per agent:
vx, vy, vtheta) for the decentralized learner, and bare tables such as ``Qx_1D`` (RL-FLC's vx
agent, also 637 x 17). Rows are the original's states, s = i_rho * 49 + i_gamma * 7 + i_phi
(0-based; MATLAB's row is s + 1) over rho 0:50:600, gamma -30:10:30 and phi -30:10:30; columns
are its actions 1..17, from the lowest speed to the highest.

Each original state is mapped through this project's own features (the cell centre's
observation gives our state index) and each action through its speed (our action index of the
same speed), so the mapping holds whatever order our features use. The policy file is the
format of a trained run's ``policies/run_R.npz``; its header records the source file, its
sha256, the variables read, the mapping and the config of the learner it fits. A job tests it
with ``evaluate.enabled=true evaluate.policy=PATH`` (:func:`dribble.results.load_evaluate_policy`).

scipy (``pip install 'dribble-rl[import]'``) reads the ``.mat`` files; it is imported only here.
"""
from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .config import ConfigError

AGENTS = ("vx", "vy", "vtheta")
# The original profile's grids, as the MATLAB code builds them (MODEL.md, Two profiles).
STATE_GRIDS = {"rho": np.arange(0.0, 601.0, 50.0), "gamma": np.arange(-30.0, 31.0, 10.0),
               "phi": np.arange(-30.0, 31.0, 10.0)}
ACTION_GRIDS = {"vx": np.linspace(0.0, 100.0, 17), "vy": np.linspace(-40.0, 40.0, 17),
                "vtheta": np.linspace(-40.0, 40.0, 17)}
N_STATES = 13 * 7 * 7
N_ACTIONS = 17
# The variables read by default, one per agent the learner learns (vx, vy, vtheta order).
DEFAULT_VARIABLES = {"decentralized": ("results.Qok_x", "results.Qok_y", "results.Qok_rot"),
                     "rl_flc": ("results.Qok_x",)}
LEARNERS = tuple(DEFAULT_VARIABLES)
TRAINED_ON = "original MATLAB simulator"
# The fields of the original's ``conf`` that fix the table's layout; checked when the file has them.
LAYOUT_CONF = {"feature_min": [0, -30, -30], "feature_step": [50, 10, 10], "feature_max": [600, 30, 30],
               "Vr_max": [100, 40, 40], "Vr_min": [1, -40, -40], "V_action_steps": [6.25, 5, 5], "Voffset": [1]}
MAPPING = ("state: the original's row s + 1, s = i_rho * 49 + i_gamma * 7 + i_phi (rho 0:50:600, gamma -30:10:30, "
           "phi -30:10:30, 0-based indices), goes to our state index of the observation (rho, gamma, phi) at that "
           "cell's centre; action: the original's column a (1..17, lowest speed first) goes to our action a - 1 of "
           "the same speed (vx 0:6.25:100, vy and vtheta -40:5:40)")


class MatImportError(ValueError):
    """A file or variable that is not an original Q table of the expected layout."""


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


MAX_MAT_BYTES = 256 * 2**20  # what a .mat may decompress to: the authors' Q tables are well under 1 MB


def decompressed_size(path: Path, limit: int) -> int:
    """The bytes a MATLAB v5 ``.mat`` file's data elements hold once decompressed, counted without keeping
    them and stopping past ``limit`` (a small file may inflate to gigabytes). Not a v5 file: 0 (scipy says why)."""
    import struct
    import zlib

    with open(path, "rb") as f:
        header = f.read(128)
        if len(header) < 128 or header[126:128] not in (b"IM", b"MI"):
            return 0
        order = "<" if header[126:128] == b"IM" else ">"
        total = 0
        while total <= limit:
            tag = f.read(8)
            if len(tag) < 8:
                break
            kind, size = struct.unpack(order + "II", tag)
            if kind >> 16:  # a small data element: its data is in its tag
                total += kind >> 16
                continue
            if kind != 15:  # miCOMPRESSED; any other element is stored as it is
                total += size
                f.seek(size + (-size % 8), 1)
                continue
            inflate, left = zlib.decompressobj(), size
            while left and total <= limit:
                chunk = f.read(min(left, 1 << 16))
                if not chunk:
                    break
                left -= len(chunk)
                total += len(inflate.decompress(chunk, limit + 1 - total))
                while inflate.unconsumed_tail and total <= limit:
                    total += len(inflate.decompress(inflate.unconsumed_tail, limit + 1 - total))
            f.seek(left, 1)
    return total


def read_mat(path: Path) -> dict[str, Any]:
    """The variables of a ``.mat`` file, structs as nested dicts; one that would decompress to more than
    :data:`MAX_MAT_BYTES` is refused before it is read."""
    try:
        import scipy.io
    except ImportError:
        raise MatImportError("reading .mat files needs scipy: pip install 'dribble-rl[import]'") from None
    path = Path(path)
    if not path.is_file():
        raise MatImportError(f"{path}: no such file")
    if decompressed_size(path, MAX_MAT_BYTES) > MAX_MAT_BYTES:
        raise MatImportError(f"{path}: decompresses to more than {MAX_MAT_BYTES // 2**20} MB; a .mat of Q tables "
                             "holds well under 1 MB (refused before reading it)")
    try:
        data = scipy.io.loadmat(path, simplify_cells=True)
    except NotImplementedError as e:  # MATLAB 7.3 files are HDF5
        raise MatImportError(f"{path}: not a readable .mat file ({' '.join(str(e).split())}; "
                             "save it in MATLAB with save(..., '-v7'))") from None
    except Exception as e:  # scipy's errors on a foreign or truncated file
        raise MatImportError(f"{path}: not a MATLAB .mat file ({type(e).__name__}: "
                             f"{' '.join(str(e).split())[:160]})") from None
    return {k: v for k, v in data.items() if not k.startswith("__")}


def variable(data: dict[str, Any], path: Path, name: str) -> tuple[np.ndarray, dict | None]:
    """The variable ``name`` (``a.b`` for field b of struct a) and the struct holding it, if any."""
    node: Any = data
    parent = None
    for i, part in enumerate(name.split(".")):
        if not isinstance(node, dict) or part not in node:
            where = ".".join(name.split(".")[:i])
            if isinstance(node, dict):
                holds = f"{where or 'the file'} holds: {', '.join(sorted(node)) or 'nothing'}"
            else:
                holds = f"{where} is a {' x '.join(map(str, np.shape(node))) or 'scalar'} {np.asarray(node).dtype}, not a struct"
            raise MatImportError(f"{path}: no variable {name!r} ({holds})")
        parent, node = node, node[part]
    table = np.asarray(node)
    if table.dtype.kind not in "fiu":  # numbers: not text, complex, a struct or a logical (bool) table
        raise MatImportError(f"{path}: variable {name!r} is not a numeric table (MATLAB class {table.dtype}); "
                             f"expected a {N_STATES} x {N_ACTIONS} double matrix")
    if table.shape != (N_STATES, N_ACTIONS):
        raise MatImportError(f"{path}: variable {name!r} has shape {' x '.join(map(str, table.shape)) or 'scalar'}; "
                             f"expected {N_STATES} x {N_ACTIONS} (states rho 13 x gamma 7 x phi 7, actions 17)")
    bad = int(np.count_nonzero(~np.isfinite(table.astype(np.float64))))
    if bad:
        raise MatImportError(f"{path}: variable {name!r} holds {bad} non-finite values; expected finite Q values")
    return table.astype(np.float64), (parent if parent is not data else None)


def check_layout(path: Path, conf: dict | None, where: str) -> dict | None:
    """The original's layout fields of ``conf`` (when the file stores them), refused if they differ."""
    if not isinstance(conf, dict) or "feature_min" not in conf:
        return None
    found = {}
    for key, expected in LAYOUT_CONF.items():
        if key not in conf:
            continue
        v = np.atleast_1d(np.asarray(conf[key], dtype=np.float64)).tolist()
        if len(v) != len(expected) or not np.allclose(v, expected):
            raise MatImportError(f"{path}: {where}.{key} is {v}; expected {expected} (the grids of the original "
                                 "profile, the only layout dribble's tables share)")
        found[key] = v
    return found


def compose(learner: str | None, method: str | None):
    """The job config the table fits: ``method=...`` (or ``learner=...``) as ``dribble`` composes it."""
    from hydra import compose as hydra_compose, initialize_config_dir

    from . import registry
    from .schema import CONF_DIR, store_schema

    registry.load_plugins()
    store_schema()
    overrides = [f"method={method}"] if method else [f"learner={learner or 'decentralized'}"]
    try:
        with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
            cfg = hydra_compose("config", overrides=overrides)
    except Exception as e:
        from .config import summarize

        raise MatImportError(f"--method={method}: not a method of dribble/conf/method/ ({summarize(e)})") from None
    if learner is not None and cfg.learner.name != learner:
        raise MatImportError(f"--method={method}: its learner is {cfg.learner.name}, not --learner={learner}")
    return cfg


def build_policy(tables: list[np.ndarray], learner) -> dict[str, np.ndarray]:
    """The learner's policy arrays holding the original tables (one per agent it learns), mapped.

    Agents the learner does not learn (RL-FLC's vy and vtheta) keep zero tables.
    """
    from dribble_plugins.learners import features as feat

    grids = learner.grids
    for i, name in enumerate(AGENTS):
        ours = grids[i, : int(learner.n_actions[i])]
        if ours.shape != ACTION_GRIDS[name].shape or not np.allclose(ours, ACTION_GRIDS[name]):
            raise MatImportError(f"learner.actions.{name} is {ours.tolist()}; expected the original's "
                                 f"{ACTION_GRIDS[name].tolist()}")
    f = learner.fspec
    if int(f[0]) != feat.ONEHOT or feat.n_features(f) != N_STATES:
        raise MatImportError("learner.features: expected onehot over the original's 13 x 7 x 7 grid")
    W = np.zeros_like(learner.W)
    idx, val = np.zeros(feat.max_active(f), dtype=np.int64), np.zeros(feat.max_active(f))
    for s in range(N_STATES):
        i_rho, i_gamma, i_phi = s // 49, (s // 7) % 7, s % 7
        obs = np.array([STATE_GRIDS["rho"][i_rho], STATE_GRIDS["gamma"][i_gamma], STATE_GRIDS["phi"][i_phi]])
        feat.features(f, obs, idx, val)
        for i, table in enumerate(tables):
            W[i, idx[0], :N_ACTIONS] = table[s]  # a - 1: speeds match (checked above)
    return {**learner.policy(), "W": W}


def import_mat(path: Path, out: Path, learner: str | None = None, variables: list[str] | None = None,
               method: str | None = None, origin: str | None = None) -> tuple[dict, dict]:
    """Write the policy file ``out`` from the original tables in ``path``; returns (arrays, header).

    ``learner`` defaults to ``method``'s, or ``decentralized``.
    """
    from omegaconf import OmegaConf

    from .identity import method_label, plugin_container
    from .results import save_policy
    from .runner import build

    path, out = Path(path), Path(out)
    if learner is not None and learner not in LEARNERS:
        raise MatImportError(f"--learner={learner}: expected one of {', '.join(LEARNERS)}")
    cfg = compose(learner, method)
    learner = str(cfg.learner.name)
    if learner not in LEARNERS:
        raise MatImportError(f"--method={method}: its learner {learner} has no tables of the original "
                             f"(expected a method of {' or '.join(LEARNERS)})")
    n = len(DEFAULT_VARIABLES[learner])
    data = read_mat(path)
    if variables is None:
        variables = list(DEFAULT_VARIABLES[learner])
        if n == 1 and len(data) == 1:  # a bare table, e.g. Qx_1D.mat
            variables = list(data)
    if len(variables) != n:
        raise MatImportError(f"--var: {len(variables)} variables given ({', '.join(variables)}); learner {learner} "
                             f"takes {n} ({', '.join(AGENTS[:n])})")
    tables, layout = [], {}
    for name in variables:
        table, parent = variable(data, path, name)
        tables.append(table)
        found = check_layout(path, parent, name.rsplit(".", 1)[0]) if parent is not None else None
        layout.update(found or {})
    layout.update(check_layout(path, data.get("conf"), "conf") or {})
    plugins = build(cfg)
    plugins.learner.begin_run(np.random.default_rng(0))
    arrays = build_policy(tables, plugins.learner)
    plugins.learner.load_policy(arrays)  # the learner's own check that the tables fit
    header = {
        "config": plugin_container(cfg), "method": method_label(cfg, plugins), "seed": 0, "run": 0,
        "trained_on": TRAINED_ON,
        "imported": {"source": str(path.resolve()), "sha256": sha256(path), "origin": origin,
                     "variables": dict(zip(AGENTS, variables)), "learner": learner, "method": method,
                     "mapping": MAPPING, "layout_checked": layout or None},
    }
    save_policy(out, arrays, header)
    OmegaConf.save(cfg, out.with_suffix(".yaml"))  # the config beside it, as for a trained run
    return arrays, header


def greedy_summary(arrays: dict, learner: str) -> str:
    """The greedy actions at gamma = phi = 0 over rho 0..600, one line per learned agent."""
    W = arrays["W"]
    rows = [(i_rho * 7 + 3) * 7 + 3 for i_rho in range(13)]
    lines = []
    for i in range(len(DEFAULT_VARIABLES[learner])):
        speeds = ACTION_GRIDS[AGENTS[i]][W[i, rows, :N_ACTIONS].argmax(axis=1)]
        lines.append(f"  {AGENTS[i]:6s} greedy at gamma = phi = 0, rho 0..600: " + " ".join(f"{v:g}" for v in speeds))
    return "\n".join(lines)


# -- the command ----------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="dribble-import",
        description="Write a dribble policy file from a Q table of the original MATLAB implementation "
                    "(a .mat file of the authors' repository), to test it with "
                    "`dribble evaluate.enabled=true evaluate.policy=OUT`.",
        epilog="Examples:\n"
               "  dribble-import resultsFull_Learn_NASh-TD-RL-Qi5.mat -o nash.npz --method nash_optimistic\n"
               "  dribble-import Qx_1D.mat -o rl_flc.npz --learner rl_flc\n"
               "  dribble-import results.mat -o dl.npz --var Qx,Qy,Qrot\n"
               "Tables are 637 x 17: rows s + 1 with s = i_rho * 49 + i_gamma * 7 + i_phi (rho 0:50:600, gamma and "
               "phi -30:10:30), columns the actions 1..17. Needs scipy: pip install 'dribble-rl[import]'.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mat", type=Path, help="the .mat file")
    parser.add_argument("-o", "--out", type=Path, default=None, help="the policy file to write (default: MAT's name "
                        "with .npz, in the current folder); its config goes beside it (.yaml)")
    parser.add_argument("--learner", choices=LEARNERS, default=None,
                        help="the learner the tables belong to: decentralized (three tables: vx, vy, vtheta) or "
                             "rl_flc (one table: vx) (default: --method's, else decentralized)")
    parser.add_argument("--var", default=None, metavar="NAMES",
                        help="the variables to read, comma-separated, in agent order (vx,vy,vtheta); a.b is field b "
                             "of struct a (default: results.Qok_x,results.Qok_y,results.Qok_rot; rl_flc: "
                             "results.Qok_x, or the file's only variable)")
    parser.add_argument("--method", default=None, help="the method of dribble/conf/method/ that learned the tables (e.g. "
                        "nash_optimistic), recorded as the policy's config (default: the learner's defaults)")
    parser.add_argument("--force", action="store_true", help="replace OUT (and its .yaml) if it exists")
    parser.add_argument("--origin", default=None, help="where the file came from, recorded in the header (e.g. "
                        "dleottau/Thesis-DRL@58ce140:resultsFull_Learn_NASh-TD-RL-Qi5.mat)")
    args = parser.parse_args(argv)
    out = args.out or Path(args.mat.with_suffix(".npz").name)
    variables = [v.strip() for v in args.var.split(",")] if args.var else None
    taken = [p for p in (out, out.with_suffix(".yaml")) if p.exists()]
    if taken and not args.force:
        print(f"dribble-import: error: {taken[0]} exists; choose another -o, or --force to replace it", file=sys.stderr)
        return 1
    try:
        arrays, header = import_mat(args.mat, out, args.learner, variables, args.method, args.origin)
    except (MatImportError, ConfigError) as e:
        print(f"dribble-import: error: {e}", file=sys.stderr)
        return 1
    except OSError as e:  # the output folder is missing or not writable: one line, naming the file
        print(f"dribble-import: error: cannot write {e.filename or out}: {e.strerror or e}", file=sys.stderr)
        return 1
    imp = header["imported"]
    print(f"read {', '.join(f'{a}={v}' for a, v in imp['variables'].items())} from {args.mat} "
          f"(sha256 {imp['sha256'][:16]}...)")
    print(greedy_summary(arrays, imp["learner"]))
    # RL-FLC has one method, the paper's baseline as it ran (its test's lookup and ball-line goal)
    selects = ("method=" + args.method if args.method
               else "method=rl_flc" if imp["learner"] == "rl_flc" else "learner=" + imp["learner"])
    print(f"wrote {out} ({header['method']}); test it with:\n"
          f"  dribble {selects} evaluate.enabled=true evaluate.policy={out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
