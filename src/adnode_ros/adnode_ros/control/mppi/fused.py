"""A fused rollout for the learned models whose ``step`` is an MLP on [features, action, z]
integrated by explicit increments (AD-NODE P1/P2 and fixed NODE with the Euler solver, the MLP,
CaDM and meta-learning baselines: ``DynamicsModel.euler_transition``).

It computes what the per-step ``model.step`` computes, up to float rounding, with less work.
Everything is feature-major (samples innermost): a layer is out [o, N] = W [o, i] × in [i, N]
(for the skinny output layer this orientation is twice as fast on the CPU), and step k reads
the rows [state (nx), sin and cos of each angle, action (nu)] of one preallocated buffer
[H+1, nx + 2·n_angles + nu, N]:

* the input normalisation is folded into the first layer (state columns scaled by
  1 / σ_feature, action columns by 1 / σ_action, the means into the bias); the components the
  network never reads (absolute position) get zero columns;
* the constant latent term W_z·z is the first layer's bias ([h1, 1]); for a latent per sample
  (z [N, nz]: a batch of episodes) z gets nz rows of its own in every step's input, written
  once per rollout, and W_z its columns in the first layer;
* the actions of all H steps are copied into their rows at once, so the action term is part of
  each step's single first-layer matmul;
* the output normalisation (σ_Δ / S, μ_Δ / S) is folded into the last layer, and its bias is a
  column read from a row of ones, so x_{k+1} = x_k + W·a + b is one ``addmm``;
* a unit quaternion, or a heading carried as a unit vector (the Sphero's cos θ, sin θ), is
  renormalised after every step, as ``layout.canonical`` does in ``model.step``;
* an angle is held as φ = θ + π inside the loop (the wrap is one ``remainder_`` per step, the
  −π one op per rollout; sin θ = −sin φ, cos θ = −cos φ go into the weights' signs);
* ReLU in place, every intermediate preallocated once per (N, H, dtype, device), the loop run
  by TorchScript where available (a third less per-op overhead than Python on the CPU; the
  same function runs as plain Python otherwise), and nothing read back from the device inside
  a rollout (no host round trips on CUDA).

The result is a [N, H+1, nx] view of the buffer (not contiguous). The folded weights are
rebuilt when any weight or statistic changes (in-place optimiser steps and ``load_state_dict``
bump a tensor's version; ``.to()`` changes its storage), so online learning stays visible to
the planner. The model's ``step`` stays the reference; tests/unit/test_mppi_fast_rollout.py
checks the two agree.
"""

from __future__ import annotations

import math
import warnings

import torch
from torch import nn


def unsupported_reason(model: object) -> str | None:
    """Why ``model`` cannot take the fused path, or None when it can."""
    get = getattr(model, "euler_transition", None)
    if get is None:
        return f"{type(model).__name__} has no euler_transition()"
    structure = get()
    if structure is None:
        return f"{getattr(model, 'kind', type(model).__name__)}: step is not explicit increments"
    net, substeps = structure
    if not isinstance(substeps, int) or substeps < 1:
        return f"substeps must be an int >= 1, got {substeps!r}"
    if not isinstance(net, nn.Sequential) or not len(net):
        return "the transition network is not an nn.Sequential"
    layers = list(net)
    expect_linear = True
    for layer in layers:
        if isinstance(layer, nn.Dropout) and layer.p == 0.0:
            continue
        if expect_linear != isinstance(layer, nn.Linear):
            return f"the transition network is not Linear/ReLU alternating: {net}"
        if not expect_linear and not isinstance(layer, nn.ReLU):
            return f"the transition network has a {type(layer).__name__}, not ReLU"
        expect_linear = not expect_linear
    if expect_linear:  # ended on a ReLU
        return "the transition network does not end with a Linear layer"
    if any(isinstance(layer, nn.Linear) and layer.bias is None for layer in layers):
        return "a Linear layer without bias"
    return None


def _unit_vector_slice(indices: tuple[int, int] | None) -> tuple[int, int] | None:
    """(start, stop) of a heading vector at adjacent indices (i, i + 1), None without one;
    ValueError for non-adjacent ones (the loop renormalises one contiguous block)."""
    if indices is None:
        return None
    first, second = indices
    if second != first + 1:
        raise ValueError(f"no fused rollout: heading vector at {indices} is not contiguous")
    return first, second + 1


def _angle_features(rows: list[torch.Tensor]) -> None:
    """rows = [φ, sin, cos] per angle: sin and cos of φ into their rows."""
    for j in range(0, len(rows), 3):
        torch.sin(rows[j], out=rows[j + 1])
        torch.cos(rows[j], out=rows[j + 2])


def _rollout_loop(full: list[torch.Tensor], state: list[torch.Tensor],
                  actions: list[torch.Tensor], angles: list[list[torch.Tensor]],
                  quat: list[list[torch.Tensor]],
                  w_in: torch.Tensor, ws: list[torch.Tensor], acts: list[torch.Tensor],
                  acts_in: list[torch.Tensor], w_out: torch.Tensor, norm: torch.Tensor,
                  h: int, substeps: int, two_pi: torch.Tensor) -> None:
    """The H steps in place. Buffers 0..H are the steps' [width + nu + 1, N] inputs
    (``full``: [state, sin, cos, action, (z,) 1], the ones row for the first layer's bias
    column) with their row views
    (``state`` [nx, N], ``actions`` [nu, N], ``angles`` [φ, sin, cos] per angle, ``quat``
    [block [4, N], q0, q1, q2, q3] or []); H+1 and H+2 are scratch for the increments inside a
    step (substeps > 1). Layer l writes ``acts[l]`` [w, N], the top rows of ``acts_in[l]``
    [w + 1, N] whose last row is ones (the next layer's bias column)."""
    for k in range(h):
        src = k
        for s in range(substeps):
            dst = k + 1 if s == substeps - 1 else h + 1 + s % 2
            torch.mm(w_in, full[src], out=acts[0])
            acts[0].relu_()
            for i in range(len(ws)):
                torch.mm(ws[i], acts_in[i], out=acts[i + 1])
                acts[i + 1].relu_()
            torch.addmm(state[src], w_out, acts_in[-1], out=state[dst])  # x + W·a + b
            if s < substeps - 1:  # inside a step the state is not made canonical
                _angle_features(angles[dst])
                actions[dst].copy_(actions[src])
            src = dst
        rows = angles[k + 1]
        for j in range(0, len(rows), 3):
            rows[j].remainder_(two_pi)  # φ to [0, 2π): θ to [−π, π) (a 0-dim tensor: a
            # Python float would be wrapped into one on every call)
        q = quat[k + 1]
        if len(q) > 0:  # ‖q‖ as a sum of squares row by row (a reduction over dim 0 of
            torch.mul(q[1], q[1], out=norm)  # [4, N] is ten times slower on the CPU)
            for i in range(2, len(q)):
                norm.addcmul_(q[i], q[i])
            q[0].div_(norm.sqrt_().clamp_min_(1e-8))
        _angle_features(rows)


_SCRIPTED: list = []


def _loop_function():
    """``_rollout_loop`` under TorchScript (scripted once; its deprecation warning silenced),
    or the plain function if scripting fails."""
    if not _SCRIPTED:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                _SCRIPTED.append(torch.jit.script(_rollout_loop))
        except Exception:  # noqa: BLE001  (no TorchScript, no source: run it as Python)
            _SCRIPTED.append(_rollout_loop)
    return _SCRIPTED[0]


class FusedRollout:
    """Fused rollouts of one model (module docstring).

    Args:
        model: a ``DynamicsModel`` for which :func:`unsupported_reason` is None.
    """

    def __init__(self, model: nn.Module) -> None:
        reason = unsupported_reason(model)
        if reason is not None:
            raise ValueError(f"no fused rollout: {reason}")
        self.model = model
        net, self.substeps = model.euler_transition()
        self.linears: list[nn.Linear] = [m for m in net if isinstance(m, nn.Linear)]
        self.norm = model.norm
        layout = model.layout
        self.nx = layout.nx
        self.nu = model.spec.nu
        self.nz = model.nz
        self.angles = [int(i) for i in layout.angle_idx.tolist()]
        self.plain = [int(i) for i in layout.plain_idx.tolist()]
        #: (start, stop) of the unit block renormalised after every step: the quaternion, or
        #: the Sphero's heading vector (cos θ, sin θ), as ``layout.canonical`` does
        self.quaternion = layout.quaternion_slice or _unit_vector_slice(layout.heading_vector)
        self.width = self.nx + 2 * len(self.angles)  # [state, sin(angles), cos(angles)]
        first = self.linears[0]
        if first.in_features != len(self.plain) + 2 * len(self.angles) + self.nu + self.nz:
            raise ValueError(f"no fused rollout: first layer reads {first.in_features} inputs, "
                             "not [features, action, z]")
        self._sources = [t for lin in self.linears for t in (lin.weight, lin.bias)] + [
            self.norm.feature_mean, self.norm.feature_std, self.norm.action_mean,
            self.norm.action_std, self.norm.delta_mean, self.norm.delta_std]
        self.loop = _loop_function()
        #: whether the loop runs under TorchScript (else as plain Python)
        self.scripted = self.loop is not _rollout_loop
        self._key: tuple | None = None
        self._buffers: dict[tuple, dict[str, torch.Tensor]] = {}

    # -- folding -------------------------------------------------------------------------
    def _source_key(self) -> tuple:
        return tuple((t._version, t.data_ptr(), t.dtype, t.device) for t in self._sources)

    @torch.no_grad()
    def _fold(self) -> None:
        """Fold normalisation into the first and last layers (rebuilt when a weight changes).
        Everything is kept feature-major: a layer computes out [o, N] = W [o, i] × in [i, N]."""
        norm, lin = self.norm, self.linears
        w1, b1 = lin[0].weight.detach(), lin[0].bias.detach()
        nf = len(self.plain) + 2 * len(self.angles)
        wf = w1[:, :nf] / norm.feature_std  # [h1, F]
        wu = w1[:, nf:nf + self.nu] / norm.action_std  # [h1, nu]
        self.w_latent = w1[:, nf + self.nu:].contiguous()  # [h1, nz]
        self.b_first = (b1 - wf @ norm.feature_mean - wu @ norm.action_mean)[:, None]  # [h1, 1]
        w_in = w1.new_zeros(w1.shape[0], self.width + self.nu + 1)  # reads the rows
        w_in[:, self.plain] = wf[:, :len(self.plain)]  # [state, sin, cos, action, 1]
        # angles are held as φ = θ + π ∈ [0, 2π) inside the loop (the wrap
        # remainder(θ + π, 2π) − π becomes one op per step, the −π one op per rollout), so
        # sin θ = −sin φ and cos θ = −cos φ: the sin and cos columns change sign
        w_in[:, self.nx:self.width] = -wf[:, len(self.plain):]
        w_in[:, self.width:self.width + self.nu] = wu
        self.w_in = w_in  # [h1, width + nu + 1]; the last column: the bias, set per rollout
        # per-sample latents: [state, sin, cos, action, z, 1] rows, W_z and the bias as columns
        self.w_in_rows = torch.cat([w_in[:, :self.width + self.nu], self.w_latent,
                                    self.b_first], dim=1).contiguous()
        # hidden layers: the bias as a last column, read from the ones row below the input
        self.hidden_w = [torch.cat([m.weight.detach(), m.bias.detach()[:, None]], 1)
                         .contiguous() for m in lin[1:-1]]  # [o, i + 1]
        scale = norm.delta_std / self.substeps
        w_out = lin[-1].weight.detach() * scale[:, None]  # [nx, h_L]
        b_out = lin[-1].bias.detach() * scale + norm.delta_mean / self.substeps  # [nx]
        # the bias as one more column, read from a row of ones under the last activation, so
        # x + W·a + b is a single addmm
        self.w_out = torch.cat([w_out, b_out[:, None]], dim=1).contiguous()  # [nx, h_L + 1]
        self._key = self._source_key()

    # -- buffers -------------------------------------------------------------------------
    def _get_buffers(self, n: int, h: int, dtype: torch.dtype, device: torch.device,
                     z_rows: int) -> _Buffers:
        key = (n, h, dtype, device, z_rows)
        buf = self._buffers.get(key)
        if buf is None:
            widths = [m.out_features for m in self.linears[:-1]]
            buf = self._buffers[key] = _Buffers(self, n, h, widths, dtype, device, z_rows)
        return buf

    def matches(self, actions: torch.Tensor, z: torch.Tensor) -> bool:
        """Whether ``actions`` and ``z`` have the model's dtype and device (else the reference
        runs)."""
        w = self.linears[0].weight
        return all(t.dtype == w.dtype and t.device == w.device for t in (actions, z))

    @torch.no_grad()
    def warm_up(self, num_samples: int, horizon: int, dtype: torch.dtype,
                device: torch.device) -> None:
        """Run rollouts of [N, H] and [1, H] zeros twice each (TorchScript optimises a function
        on its first calls: ~0.1 s), so the first control step is not slow. Nothing is kept
        but the buffers. A dtype or device other than the model's: nothing to warm."""
        w = self.linears[0].weight
        if dtype != w.dtype or torch.device(device) != w.device:
            return
        state = torch.zeros(self.nx, dtype=dtype, device=device)
        z = torch.zeros(1, self.nz, dtype=dtype, device=device)
        for n in (num_samples, 1):
            actions = torch.zeros(n, horizon, self.nu, dtype=dtype, device=device)
            for _ in range(2):
                self.rollout(state, actions, z)

    # -- the rollout ---------------------------------------------------------------------
    @torch.no_grad()
    def rollout(self, state: torch.Tensor, actions: torch.Tensor,
                z: torch.Tensor) -> torch.Tensor:
        """state [nx] (or one per sample [N, nx]), actions [N, H, nu], z [1, nz] or [N, nz]
        -> states [N, H+1, nx] (row 0 = ``state``): a view of the feature-major buffer
        [H+1, ·, N] (samples innermost, not contiguous), overwritten by the next rollout of
        the same shape."""
        if self._key != self._source_key():
            self._fold()
        n, h, _ = actions.shape
        per_sample = z.shape[0] > 1
        buf = self._get_buffers(n, h, actions.dtype, actions.device,
                                self.nz if per_sample else 0)
        buf.actions.copy_(actions.permute(1, 2, 0))  # the action rows of all H steps at once
        if per_sample:  # z's rows of every step at once, W_z in the first layer
            buf.z.copy_(z.t().expand_as(buf.z))
            w_in = self.w_in_rows
        else:  # the first layer's bias column (read from the ones row): b + W_z·z
            torch.addmm(self.b_first, self.w_latent, z.t(), out=self.w_in[:, -1:])
            w_in = self.w_in
        buf.state[0].copy_(state[:, None] if state.dim() == 1 else state.t())
        for rows in buf.angle_trajectories:  # φ = θ + π
            rows[0].add_(torch.pi)
        _angle_features(buf.angles[0])
        self.loop(buf.full, buf.state, buf.actions_k, buf.angles, buf.quat,
                  w_in, self.hidden_w, buf.acts, buf.acts_in, self.w_out, buf.norm, h,
                  self.substeps, buf.two_pi)
        for rows in buf.angle_trajectories:  # θ = φ − π for every step at once
            rows.sub_(torch.pi)
        return buf.states


class _Buffers:
    """Everything one (N, H, dtype, device, z rows) needs, allocated once, with the views the
    loop uses precomputed (a view costs a dispatcher call); ``z_rows``: nz rows of a per-sample
    latent in every step's input (0: z is the bias column)."""

    def __init__(self, fused: FusedRollout, n: int, h: int, widths: list[int],
                 dtype: torch.dtype, device: torch.device, z_rows: int = 0) -> None:
        kw = {"dtype": dtype, "device": device}
        nx, na, width = fused.nx, len(fused.angles), fused.width
        # steps 0..H, then two scratch buffers for the increments inside a step
        scratch = 2 if fused.substeps > 1 else 0
        traj = torch.empty(h + 1 + scratch, width + fused.nu + z_rows + 1, n, **kw)
        traj[:, -1] = 1.0  # the ones row: the first layer's bias column reads it
        self.actions = traj[:h, width:width + fused.nu]  # [H, nu, N]: u_k in step k's rows
        #: [steps, nz, N]: the per-sample latent's rows (every step and scratch buffer)
        self.z = traj[:, width + fused.nu:width + fused.nu + z_rows]
        self.full = list(traj.unbind(0))  # [width + nu, N] each
        self.state = [x[:nx] for x in self.full]
        self.actions_k = [x[width:width + fused.nu] for x in self.full]
        self.angles = [[r for j, i in enumerate(fused.angles)
                        for r in (x[i], x[nx + j], x[nx + na + j])] for x in self.full]
        self.quat: list[list[torch.Tensor]] = [[] for _ in self.full]
        if fused.quaternion is not None:
            s, e = fused.quaternion
            self.quat = [[x[s:e], *x[s:e].unbind(0)] for x in self.full]
        self.angle_trajectories = [traj[:h + 1, i] for i in fused.angles]  # [H+1, N] each
        self.states = traj[:h + 1, :nx].permute(2, 0, 1)  # [N, H+1, nx] view
        self.norm = torch.empty(n, **kw)
        self.two_pi = torch.tensor(2.0 * math.pi, **kw)
        # every activation has a row of ones below it (the next layer's bias column)
        self.acts_in = [torch.empty(w + 1, n, **kw) for w in widths]
        for a in self.acts_in:
            a[-1] = 1.0
        self.acts = [a[:-1] for a in self.acts_in]
