"""PPOStudent's fused minibatch step: the same gradients as autograd, in a few large ops.

A PPO minibatch on small MLPs is bound by per-operation overhead, not arithmetic (two 64x64
tanh MLPs at batch 64 are about 5 MFLOP forward and backward, a tenth of a millisecond on one
core, where autograd spends 2-3 ms). This step computes the clipped-surrogate, value and
entropy losses and their gradients by hand, with the policy and value networks fused per
layer: the first layers, which share their input, are one matrix product; each deeper layer
is one batched product over the two stacked networks. The gradients are written to the
parameters' ``.grad`` and the student's own optimiser steps, so the parameters, the optimiser
state and ``state_dict`` are those of the autograd path (tests compare both to float32
rounding).

Gradients of ``min(A r, A clip(r))`` follow torch's conventions: where ``r`` lies in the clip
range (boundaries included) both branches are equal and the gradient is ``A``; outside it, the
unclipped branch's gradient where it is the smaller, else zero.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from torch import nn

__all__ = ["FusedPPOStep"]

_LOG_2PI = math.log(2.0 * math.pi)


class FusedPPOStep:
    """Hand-written forward and backward of PPOStudent's minibatch loss (see the module
    docstring); ``step`` sets ``.grad`` of every parameter and returns the loss terms."""

    def __init__(self, student: Any) -> None:
        self.s = student
        self.pi = [m for m in student.pi_net.modules() if isinstance(m, nn.Linear)]
        self.vf = [m for m in student.vf_net.modules() if isinstance(m, nn.Linear)]
        if len(self.pi) != len(self.vf) or len(self.pi) < 2:
            raise ValueError("the fused step needs policy and value MLPs of the same depth (>= 1 hidden layer)")
        self.relu = student.activation == "relu"

    def _act(self, z: torch.Tensor) -> torch.Tensor:
        return torch.relu(z) if self.relu else torch.tanh(z)

    def _dact(self, g: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        return g * (h > 0) if self.relu else g * (1.0 - h * h)

    @torch.no_grad()
    def step(self, obs: torch.Tensor, act: torch.Tensor, adv: torch.Tensor, old_logp: torch.Tensor,
             ret: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        s = self.s
        pi, vf = self.pi, self.vf
        nh = len(pi) - 1  # hidden layers
        b = obs.shape[0]
        h1 = pi[0].out_features
        # ---------------------------------------------------------------- forward
        w1 = torch.cat([pi[0].weight, vf[0].weight])  # (2 h1, obs)
        b1 = torch.cat([pi[0].bias, vf[0].bias])
        hcat = self._act(torch.addmm(b1, obs, w1.t()))  # (b, 2 h1)
        hs = [hcat.view(b, 2, h1).transpose(0, 1)]  # (2, b, h1)
        ws = []
        for k in range(1, nh):
            w = torch.stack([pi[k].weight, vf[k].weight])  # (2, out, in)
            bias = torch.stack([pi[k].bias, vf[k].bias]).unsqueeze(1)
            ws.append(w)
            hs.append(self._act(torch.baddbmm(bias, hs[-1], w.transpose(1, 2))))
        hp, hv = hs[-1][0], hs[-1][1]
        mean = torch.addmm(pi[-1].bias, hp, pi[-1].weight.t())  # (b, act)
        v = torch.addmm(vf[-1].bias, hv, vf[-1].weight.t()).view(-1)  # (b,)
        log_std = s.log_std
        inv_std = torch.exp(-log_std)
        diff = act - mean
        z = diff * inv_std
        logp = (-0.5 * z * z - log_std - 0.5 * _LOG_2PI).sum(-1)
        ratio = torch.exp(logp - old_logp)
        lo, hi = 1.0 - s.clip_range, 1.0 + s.clip_range
        clipped = ratio.clamp(lo, hi)
        u1, u2 = adv * ratio, adv * clipped
        pg = -torch.minimum(u1, u2).mean()
        err = v - ret
        vloss = (err * err).mean()
        entropy = (0.5 + 0.5 * _LOG_2PI + log_std).sum()
        # ---------------------------------------------------------------- backward
        pass_through = ((ratio >= lo) & (ratio <= hi)) | (u1 < u2)
        g_logp = torch.where(pass_through, adv * ratio, 0.0) * (-1.0 / b)  # d pg / d logp
        g_mean = (g_logp.unsqueeze(1) * z) * inv_std  # d logp / d mean = z / std
        g_logstd = (g_logp.unsqueeze(1) * (z * z - 1.0)).sum(0) - s.ent_coef
        g_v = err * (2.0 * s.vf_coef / b)  # (b,)
        pi[-1].weight.grad = g_mean.t() @ hp
        pi[-1].bias.grad = g_mean.sum(0)
        vf[-1].weight.grad = g_v.unsqueeze(0) @ hv
        vf[-1].bias.grad = g_v.sum(0, keepdim=True)
        gh = torch.stack([g_mean @ pi[-1].weight, torch.outer(g_v, vf[-1].weight[0])])  # (2, b, h)
        for k in range(nh - 1, 0, -1):
            gz = self._dact(gh, hs[k])
            gw = torch.bmm(gz.transpose(1, 2), hs[k - 1])  # (2, out, in)
            gb = gz.sum(1)
            pi[k].weight.grad, vf[k].weight.grad = gw[0], gw[1]
            pi[k].bias.grad, vf[k].bias.grad = gb[0], gb[1]
            gh = torch.bmm(gz, ws[k - 1])
        gz1 = self._dact(gh, hs[0]).transpose(0, 1).reshape(b, 2 * h1)  # (b, 2 h1)
        gw1 = gz1.t() @ obs
        gb1 = gz1.sum(0)
        pi[0].weight.grad, vf[0].weight.grad = gw1[:h1], gw1[h1:]
        pi[0].bias.grad, vf[0].bias.grad = gb1[:h1], gb1[h1:]
        log_std.grad = g_logstd
        return pg, vloss, entropy, ratio
