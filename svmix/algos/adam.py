"""Adam as torch's ``Adam(fused=True)`` computes it, without ``torch.optim``.

Why not ``torch.optim.Adam``: every ``torch.optim.Optimizer`` (fused, foreach or the
per-tensor loop alike) imports ``torch._dynamo`` the first time it adds a parameter group or
steps (its methods are wrapped in ``torch._disable_dynamo``). That import costs about a
second of every training process's start-up, for a compiler svmix never uses.

:class:`FusedAdam` calls the same kernel, ``torch._fused_adam_``, after the same step-count
increment, so its updates are torch's fused Adam's to the bit. Its ``state_dict`` has
torch's layout, so checkpoints written by either load into the other.
"""

from __future__ import annotations

from typing import Any, Iterable

import torch

__all__ = ["FusedAdam", "fused_kernel_available"]


def fused_kernel_available() -> bool:
    return hasattr(torch, "_fused_adam_")


class FusedAdam:
    """Adam (no weight decay, no amsgrad) on CPU or CUDA float tensors: ``step``,
    ``zero_grad``, ``state_dict``/``load_state_dict`` and ``param_groups`` as in torch."""

    def __init__(self, params: Iterable[torch.nn.Parameter], lr: float,
                 betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        params = list(params)
        if not params:
            raise ValueError("FusedAdam got an empty parameter list")
        if len({id(p) for p in params}) != len(params):
            raise ValueError("FusedAdam got a parameter twice")
        if not lr >= 0.0:
            raise ValueError(f"lr={lr!r} is invalid: must be >= 0")
        # the keys torch's Adam keeps per group, so state_dict() matches its layout
        self.param_groups: list[dict[str, Any]] = [{
            "params": params, "lr": float(lr), "betas": tuple(betas), "eps": float(eps),
            "weight_decay": 0, "amsgrad": False, "maximize": False, "foreach": None,
            "capturable": False, "differentiable": False, "fused": True,
            "decoupled_weight_decay": False}]
        self.state: dict[torch.nn.Parameter, dict[str, torch.Tensor]] = {}

    def _params(self) -> list[torch.nn.Parameter]:
        return [p for g in self.param_groups for p in g["params"]]

    def zero_grad(self, set_to_none: bool = True) -> None:
        for p in self._params():
            if p.grad is None:
                continue
            if set_to_none:
                p.grad = None
            else:
                p.grad.detach_().zero_()

    def _state_of(self, p: torch.nn.Parameter) -> dict[str, torch.Tensor]:
        s = self.state.get(p)
        if s is None:  # as torch initialises it (fused: a float32 step tensor on p's device)
            s = self.state[p] = {
                "step": torch.zeros((), dtype=torch.float32, device=p.device),
                "exp_avg": torch.zeros_like(p, memory_format=torch.preserve_format),
                "exp_avg_sq": torch.zeros_like(p, memory_format=torch.preserve_format)}
        return s

    @torch.no_grad()
    def step(self) -> None:
        """One Adam step of every parameter that has a gradient (others are left alone, as
        torch does)."""
        for g in self.param_groups:
            ps = [p for p in g["params"] if p.grad is not None]
            if not ps:
                continue
            if any(p.grad.is_sparse for p in ps):
                raise RuntimeError("FusedAdam does not support sparse gradients")
            states = [self._state_of(p) for p in ps]
            steps = [s["step"] for s in states]
            torch._foreach_add_(steps, 1)
            beta1, beta2 = g["betas"]
            torch._fused_adam_(
                ps, [p.grad for p in ps], [s["exp_avg"] for s in states],
                [s["exp_avg_sq"] for s in states], [], steps, amsgrad=False, lr=g["lr"],
                beta1=beta1, beta2=beta2, weight_decay=0.0, eps=g["eps"], maximize=False,
                grad_scale=None, found_inf=None)

    def state_dict(self) -> dict[str, Any]:
        index = {p: i for i, p in enumerate(self._params())}
        groups, start = [], 0
        for g in self.param_groups:
            groups.append({**{k: v for k, v in g.items() if k != "params"},
                           "params": list(range(start, start + len(g["params"])))})
            start += len(g["params"])
        return {"state": {index[p]: dict(s) for p, s in self.state.items()},
                "param_groups": groups}

    def load_state_dict(self, sd: dict[str, Any]) -> None:
        """A state_dict of this class or of torch's Adam (fused or not) over the same
        parameters, in the same order."""
        groups = sd["param_groups"]
        if len(groups) != len(self.param_groups) or any(
                len(a["params"]) != len(b["params"]) for a, b in zip(groups, self.param_groups)):
            raise ValueError("loaded optimizer state does not match the parameters "
                             "(different number of groups or parameters)")
        if any(g.get("amsgrad") or g.get("weight_decay") or g.get("maximize") for g in groups):
            raise ValueError("loaded optimizer state uses amsgrad, weight decay or maximize, "
                             "which FusedAdam does not do")
        params = self._params()
        ids = [i for g in groups for i in g["params"]]
        by_id = dict(zip(ids, params))
        state = {}
        for i, s in sd["state"].items():
            p = by_id[int(i)]
            state[p] = {
                "step": torch.as_tensor(s["step"], dtype=torch.float32).to(p.device).clone(),
                "exp_avg": s["exp_avg"].to(device=p.device, dtype=p.dtype).clone(),
                "exp_avg_sq": s["exp_avg_sq"].to(device=p.device, dtype=p.dtype).clone()}
        self.state = state
        for mine, theirs in zip(self.param_groups, groups):
            mine["lr"], mine["betas"], mine["eps"] = (
                float(theirs["lr"]), tuple(theirs["betas"]), float(theirs["eps"]))
