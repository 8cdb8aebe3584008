"""A fused rollout for the learned models whose ``step`` is an MLP on [features, action, z]
integrated by explicit increments (AD-NODE P1/P2 and fixed NODE with the Euler solver, the MLP,
CaDM and meta-learning baselines: ``DynamicsModel.euler_transition``).

It computes what the per-step ``model.step`` computes, up to float rounding, with less work:

* the input normalisation is folded into the first layer (the state columns are scaled by
  1 / σ_feature, the action columns by 1 / σ_action, the means into the bias);
* the constant latent term W_z·z goes into the first layer's bias ([h1], or a per-sample [N, h1]
  for z [N, nz]);
* the action term of all H steps is one matmul [H·N, nu] × [nu, h1] before the loop;
* the feature map is a preallocated [N, nx + 2·n_angles] buffer (the state, then sin and cos of
  each angle), so the first layer reads the raw state through zero columns for the components
  the network never sees (absolute position) and the plain ones scaled;
* the output normalisation (σ_Δ / S, μ_Δ / S) is folded into the last layer;
* one matmul per layer over all N samples, ReLU in place, every intermediate in preallocated
  buffers (allocated once per (N, H, dtype, device)), no host round trips (nothing is read back
  from the device inside a rollout).

The folded weights are rebuilt when any weight or statistic changes (in-place optimiser steps
and ``load_state_dict`` bump a tensor's version; ``.to()`` changes its storage), so online
learning stays visible to the planner. The model's ``step`` stays the reference; the
equivalence test (tests/unit/test_mppi_fast_rollout.py) checks the two agree.
"""

from __future__ import annotations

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
        if isinstance(layer, nn.Dropout) and (layer.p == 0.0 or not net.training):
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
        self.quaternion = layout.quaternion_slice
        self.width = self.nx + 2 * len(self.angles)  # [state, sin(angles), cos(angles)]
        first = self.linears[0]
        if first.in_features != len(self.plain) + 2 * len(self.angles) + self.nu + self.nz:
            raise ValueError(f"no fused rollout: first layer reads {first.in_features} inputs, "
                             "not [features, action, z]")
        self._sources = [t for lin in self.linears for t in (lin.weight, lin.bias)] + [
            self.norm.feature_mean, self.norm.feature_std, self.norm.action_mean,
            self.norm.action_std, self.norm.delta_mean, self.norm.delta_std]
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
        w_state = w1.new_zeros(w1.shape[0], self.width)  # reads [state, sin, cos] rows
        w_state[:, self.plain] = wf[:, :len(self.plain)]
        w_state[:, self.nx:] = wf[:, len(self.plain):]
        self.w_state = w_state  # [h1, width]
        self.w_action = wu.contiguous()  # [h1, nu]
        self.hidden = [(m.weight.detach(), m.bias.detach()[:, None]) for m in lin[1:-1]]
        scale = norm.delta_std / self.substeps
        self.w_out = (lin[-1].weight.detach() * scale[:, None]).contiguous()  # [nx, h_L]
        self.b_out = (lin[-1].bias.detach() * scale + norm.delta_mean / self.substeps)[:, None]
        self._key = self._source_key()

    # -- buffers -------------------------------------------------------------------------
    def _get_buffers(self, n: int, h: int, dtype: torch.dtype,
                     device: torch.device) -> dict[str, torch.Tensor]:
        key = (n, h, dtype, device)
        buf = self._buffers.get(key)
        if buf is None:
            kw = {"dtype": dtype, "device": device}
            widths = [m.out_features for m in self.linears[:-1]]
            buf = {"actions": torch.empty(h, self.nu, n, **kw),
                   "first": torch.empty(h, widths[0], n, **kw),
                   "x": torch.empty(2, self.width, n, **kw),
                   "out": torch.empty(self.nx, n, **kw),
                   "norm": torch.empty(1, n, **kw)}
            for i, w in enumerate(widths):
                buf[f"h{i}"] = torch.empty(w, n, **kw)
            self._buffers[key] = buf
        return buf

    def matches(self, actions: torch.Tensor, z: torch.Tensor) -> bool:
        """Whether ``actions`` and ``z`` have the model's dtype and device (else the reference
        runs)."""
        w = self.linears[0].weight
        return all(t.dtype == w.dtype and t.device == w.device for t in (actions, z))

    # -- the rollout ---------------------------------------------------------------------
    @torch.no_grad()
    def rollout(self, states: torch.Tensor, actions: torch.Tensor, z: torch.Tensor) -> None:
        """Fill ``states`` [N, H+1, nx] (row 0 already the current state) from actions
        [N, H, nu] and z [1, nz] or [N, nz]."""
        if self._key != self._source_key():
            self._fold()
        n, h, _ = actions.shape
        buf = self._get_buffers(n, h, actions.dtype, actions.device)
        # the action and latent terms of all H steps: [h1, nu] × [H, nu, N] (+ bias)
        acts_t = buf["actions"]
        acts_t.copy_(actions.permute(1, 2, 0))
        first = buf["first"]
        torch.matmul(self.w_action, acts_t, out=first)
        if z.shape[0] == 1:
            first.add_(torch.addmm(self.b_first, self.w_latent, z.t()))  # [h1, 1]
        else:
            first.add_(torch.addmm(self.b_first, self.w_latent, z.t()))  # [h1, N]
        xs = buf["x"]
        cur = xs[0]
        nx = self.nx
        cur[:nx].copy_(states[:, 0].t())
        self._angle_features(cur)
        out, norm = buf["out"], buf["norm"]
        acts = [buf[f"h{i}"] for i in range(len(self.linears) - 1)]
        side = 0
        for k in range(h):
            for s in range(self.substeps):
                side = 1 - side
                nxt = xs[side]
                a = torch.addmm(first[k], self.w_state, cur, out=acts[0]).relu_()
                for (w, b), o in zip(self.hidden, acts[1:]):
                    a = torch.addmm(b, w, a, out=o).relu_()
                torch.addmm(self.b_out, self.w_out, a, out=out)
                torch.add(cur[:nx], out, out=nxt[:nx])
                cur = nxt
                if s + 1 < self.substeps:  # inside a step the state is not made canonical
                    self._angle_features(cur)
            self._canonical(cur, norm)
            self._angle_features(cur)
            states[:, k + 1].copy_(cur[:nx].t())

    def _angle_features(self, x: torch.Tensor) -> None:
        """sin and cos of the angle rows of x [width, N] into its last 2·A rows."""
        na, nx = len(self.angles), self.nx
        for j, i in enumerate(self.angles):
            torch.sin(x[i], out=x[nx + j])
            torch.cos(x[i], out=x[nx + na + j])

    def _canonical(self, x: torch.Tensor, norm: torch.Tensor) -> None:
        """``StateLayout.canonical`` in place on the state rows of x [width, N]: angles
        wrapped to [−π, π) (the same remainder formula), quaternion renormalised."""
        for i in self.angles:
            x[i].add_(torch.pi).remainder_(2.0 * torch.pi).sub_(torch.pi)
        if self.quaternion is not None:
            s, e = self.quaternion
            q = x[s:e]
            row = norm[0]  # ‖q‖ per sample as a sum of squares row by row (a reduction over
            torch.mul(q[0], q[0], out=row)  # dim 0 of [4, N] is ten times slower on the CPU)
            for i in range(1, e - s):
                row.addcmul_(q[i], q[i])
            q.div_(row.sqrt_().clamp_min_(1e-8))
