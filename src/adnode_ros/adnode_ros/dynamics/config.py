"""Model kinds and the architecture description every checkpoint stores (``ModelConfig``).

Kinds are named as in ``eval/paper_reported.yaml``. Sizes are the paper's (Appendix
"Implementation Details of Dynamics Learning" / "of Baselines"); where the paper is silent the
choice is ours and marked so.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from adnode_ros.robots.registry import get_robot

KINDS = ("mlp_p1", "mlp_p2", "cadm", "meta", "fixed_node", "adnode_p1", "adnode_p2")
NODE_KINDS = ("fixed_node", "adnode_p1", "adnode_p2")
SOLVERS = ("euler", "midpoint", "rk4")
#: How a history latent is returned to its consumers (the latent node, the evaluation, the
#: prediction errors): ``raw`` = h's output as it is (the paper's inference); ``nearest`` =
#: the nearest point of the support g(anchors), the Phase 1 latents of the training factors
#: (see :attr:`ModelConfig.latent_anchors`), so the state net is only ever asked about
#: latents it was trained on.
DECODINGS = ("raw", "nearest")
#: The kinds whose history latent regresses a Phase 1 latent g(e), so ``nearest`` applies.
DECODABLE_KINDS = ("adnode_p2", "mlp_p2")
#: Where each kind's deployment latent z comes from: ``env`` = encode_env(e_k) every step,
#: ``env0`` = encode_env(e₀) once at the episode start and held, ``history`` =
#: encode_history(the last M pairs) every step.
LATENT_SOURCE = {"mlp_p1": "env", "mlp_p2": "history", "cadm": "history", "meta": "history",
                 "fixed_node": "env0", "adnode_p1": "env", "adnode_p2": "history"}


@dataclass(frozen=True)
class ModelConfig:
    """Architecture of one model (everything needed to rebuild it before loading weights).

    Attributes:
        kind: one of :data:`KINDS`.
        robot: platform name (``diffdrive``, ``quadrotor``, ``msd``).
        nz: latent size (8 in the paper for every model and robot).
        main_hidden: hidden widths of the state net (NODE), main net (MLP) or forward model
            (CaDM, meta).
        env_hidden: hidden widths of the environment / privileged-factor encoder g.
        history_net: ``mlp`` (flattened history) or ``cnn`` (1D-CNN) for the history encoder.
        history_hidden: hidden widths of the history-encoder MLP (for ``cnn``: of the linear
            head after the convolutions).
        conv_channels: channels of each hidden Conv1d layer (ours; the paper gives none).
        backward_hidden: hidden widths of CaDM's backward model.
        dropout: dropout probability in the 1D-CNN adaptive module (ours; not in the paper).
        solver: torchdiffeq fixed-grid method for the NODE kinds (``euler`` in the paper).
        solver_substeps: integration steps per control period dt.
        history_len: M, the number of past (state, action) pairs.
        latent_decoding: one of :data:`DECODINGS` (``nearest`` for adnode_p2 / mlp_p2 only).
        latent_anchors: environment factors [K][ne] whose g(e) are the latent support of the
            ``nearest`` decoding: the distinct training factors when training used few
            (textures), else a grid over their range (training/phase2.py
            ``latent_anchors``). Stored with every adnode_p2 / mlp_p2 checkpoint, so its
            decoding can be switched without retraining.
    """

    kind: str
    robot: str
    nz: int = 8
    main_hidden: tuple[int, ...] = (64, 64)
    env_hidden: tuple[int, ...] = (64,)
    history_net: str = "mlp"
    history_hidden: tuple[int, ...] = (64,)
    conv_channels: int = 32
    backward_hidden: tuple[int, ...] = ()
    dropout: float = 0.1
    solver: str = "euler"
    solver_substeps: int = 1
    history_len: int = 5
    latent_decoding: str = "raw"
    latent_anchors: tuple[tuple[float, ...], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"unknown model kind {self.kind!r}; choose one of {', '.join(KINDS)}")
        get_robot(self.robot)
        if self.solver not in SOLVERS:
            raise ValueError(f"unknown solver {self.solver!r}; choose one of {', '.join(SOLVERS)}")
        if self.history_net not in ("mlp", "cnn"):
            raise ValueError(f"history_net must be 'mlp' or 'cnn', got {self.history_net!r}")
        if self.latent_decoding not in DECODINGS:
            raise ValueError(f"unknown latent_decoding {self.latent_decoding!r}; choose one of "
                             f"{', '.join(DECODINGS)}")
        if self.latent_decoding != "raw" and self.kind not in DECODABLE_KINDS:
            raise ValueError(f"latent_decoding {self.latent_decoding!r} needs a history latent "
                             f"regressed onto g(e) ({', '.join(DECODABLE_KINDS)}); "
                             f"{self.kind} has none")
        ne = get_robot(self.robot).ne
        if any(len(a) != ne for a in self.latent_anchors):
            raise ValueError(f"latent_anchors must each hold the robot's {ne} environment "
                             f"factors")
        if self.latent_decoding == "nearest" and not self.latent_anchors:
            raise ValueError("latent_decoding 'nearest' needs latent_anchors (the training "
                             "factors); retrain the checkpoint or keep 'raw'")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> ModelConfig:
        """Inverse of :meth:`to_dict` (lists become tuples); unknown keys raise ValueError."""
        names = {f.name for f in fields(cls)}
        unknown = set(d) - names
        if unknown:
            raise ValueError(f"unknown model config keys: {sorted(unknown)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        if "latent_anchors" in values:
            values["latent_anchors"] = tuple(tuple(float(x) for x in a)
                                             for a in values["latent_anchors"])
        return cls(**values)


def default_config(robot: str, kind: str, nz: int = 8, solver: str = "euler") -> ModelConfig:
    """The paper's architecture for ``kind`` on ``robot``.

    AD-NODE / fixed NODE: state net 2×64 (diffdrive, msd) or 3×64 (quadrotor), g 1×64,
    h MLP 1×64 (diffdrive, msd) or 1D-CNN + 1×64 head (quadrotor). MLP P1/P2: main 3×64,
    encoders 2×64. CaDM: forward and backward 2×128, context encoder 1×64. Meta: variational
    encoder 2×64, forward 2×128.
    """
    spec = get_robot(robot)
    m = spec.history_len
    if kind in NODE_KINDS:
        main = (64, 64, 64) if robot == "quadrotor" else (64, 64)
        hist_net = "cnn" if robot == "quadrotor" else "mlp"
        # dropout only in the 1D-CNN, as the paper describes; none in the MLP module
        return ModelConfig(kind, robot, nz, main, (64,), hist_net, (64,),
                           dropout=0.1 if hist_net == "cnn" else 0.0, solver=solver,
                           history_len=m)
    if kind in ("mlp_p1", "mlp_p2"):
        return ModelConfig(kind, robot, nz, (64, 64, 64), (64, 64), "mlp", (64, 64),
                           dropout=0.0, solver=solver, history_len=m)
    if kind == "cadm":
        return ModelConfig(kind, robot, nz, (128, 128), (), "mlp", (64,),
                           backward_hidden=(128, 128), dropout=0.0, solver=solver, history_len=m)
    if kind == "meta":
        return ModelConfig(kind, robot, nz, (128, 128), (), "mlp", (64, 64), dropout=0.0,
                           solver=solver, history_len=m)
    raise ValueError(f"unknown model kind {kind!r}; choose one of {', '.join(KINDS)}")
