"""A frozen field's d(x, goal) and ∇ₓd without torch: the descent's inference path (issue 42).

A descent asks the field about 60 times a query, one configuration at a time, and torch spends
most of each such call on its own per-operator overhead (experiments/speed/bench_inference.py). Here
the weights are read once and folded (``fold``, by closed_form.py's own ``_goal_fold``): the goal
and the bound normalisation go into the first layer as ``frozen_goal_distance_and_gradient`` does,
so both symmetric rows f([x̂, ŷ]) and f([ŷ, x̂]) start from one product x @ first. Then:

- ``fused_goal_evaluator``: the forward pass (residual GELU blocks, SoftPlus head), its input
  VJP and d = ‖x − y‖(1 + τ), ∇d in one C function (fused_kernel.c, float64, one point after
  another in a fixed order: a point's answer does not depend on the points beside it; no
  -march, no FMA contraction, so its own arithmetic does not depend on the instruction set:
  GCC's AVX2 clone, picked at load time, computes the same numbers; GELU's erf and exp come
  from glibc's libmvec two at a time where it links, else from libm, and either may pick
  other code on another CPU, in the last bits). It is compiled on
  first use with the system's C compiler (``$CC``, else ``cc``; a fraction of a second, once
  per machine) into the package's cache folder (core/cache.py), and loaded with ctypes in a
  fraction of a millisecond per process, so the first query of a process pays nothing.
  Without a working compiler it returns None (one warning says so) and the caller keeps
  torch.
- ``numpy_goal_evaluator``: the same expression in plain numpy, line for line: the readable
  reference the compiled one is tested against.

Only the paper's model (``GeodesicModel`` without Fourier features) is covered; for anything
else both return None.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import math
import os
import platform
import shutil
import subprocess
import warnings
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy.special import erf

from cspace_geodesic.core.cache import default_cache_dir
from cspace_geodesic.field.closed_form import _goal_fold
from cspace_geodesic.field.model import GeodesicModel

_INV_SQRT2 = 1.0 / math.sqrt(2.0)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
KERNEL_SOURCE = Path(__file__).with_name("fused_kernel.c")
COMPILE_FLAGS = ("-O3", "-ffp-contract=off", "-fPIC", "-shared")
BUILDS = ((("-DUSE_MVEC",), ("-lmvec", "-lm")), ((), ("-lm",)))
"""The kernel's builds, tried in order (extra flags, libraries): with glibc's libmvec (GELU's erf
and exp two at a time), else plain libm."""

Evaluator = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class FoldedField:
    """The weights of d(·, goal), float64, C-contiguous, with the goal folded in."""

    first: np.ndarray  # [dim, 2·width]: x @ first + bias = both rows' first pre-activations
    bias: np.ndarray  # [2·width]
    hidden: np.ndarray  # [L, width, width]: the residual blocks' weights (for the VJP)
    hidden_t: np.ndarray  # [L, width, width]: the same, transposed (for the forward pass)
    hidden_bias: np.ndarray  # [L, width]
    head: np.ndarray  # [width]
    head_bias: float
    back: np.ndarray  # [2·width, dim]: ∂(first pre-activations)/∂x, halved (τ is the mean)
    goal: np.ndarray  # [dim]


_FOLDED: weakref.WeakKeyDictionary[GeodesicModel, tuple[tuple, FoldedField]] = (
    weakref.WeakKeyDictionary())


def fold(model: GeodesicModel, goal: np.ndarray) -> FoldedField | None:
    """The weights of ``model`` as they are now, for d(·, ``goal`` [dim]); None for a model
    this module does not cover (module docstring). The folding is closed_form.py's
    ``_goal_fold`` (float64, cached there while the weights and the goal stay the same); its
    numpy copy is cached beside it."""
    if type(model) is not GeodesicModel or model.encoding is not None:
        return None
    folded = _goal_fold(model, torch.as_tensor(np.asarray(goal, dtype=np.float64)),
                        torch.float64)
    hit = _FOLDED.get(model)
    if hit is not None and hit[0] is folded:
        return hit[1]

    def array(t: torch.Tensor) -> np.ndarray:
        return np.ascontiguousarray(t.detach().cpu().numpy())

    first, bias, back, *params = folded  # params: W₀, b₀, W₁, b₁, …, w_head, b_head
    hidden = np.stack([array(w) for w in params[2:-2:2]])
    out = FoldedField(
        first=array(first), bias=array(bias), hidden=hidden,
        hidden_t=np.ascontiguousarray(hidden.transpose(0, 2, 1)),
        hidden_bias=np.stack([array(b) for b in params[3:-2:2]]),
        head=array(params[-2]).reshape(-1).copy(), head_bias=float(params[-1].reshape(-1)[0]),
        back=array(back), goal=np.ascontiguousarray(goal, dtype=np.float64))
    _FOLDED[model] = (folded, out)
    return out


def _built(compiler: str | None, flags: tuple[str, ...], libraries: tuple[str, ...]) -> Path:
    """The kernel built with ``flags`` and linked to ``libraries`` in the cache folder (built
    now unless a previous process did); OSError or CalledProcessError when it does not build."""
    source = KERNEL_SOURCE.read_bytes()
    key = hashlib.sha256(b"\0".join([source, " ".join(COMPILE_FLAGS + flags + libraries).encode(),
                                      platform.machine().encode(), platform.system().encode(),
                                      str(compiler).encode()])).hexdigest()[:16]
    library = default_cache_dir() / f"fused_kernel-{key}.so"
    if library.is_file():
        return library
    if compiler is None:
        raise OSError("no C compiler: neither $CC nor cc nor gcc")
    library.parent.mkdir(parents=True, exist_ok=True)
    partial = library.with_name(f"{library.stem}.{os.getpid()}.part")
    subprocess.run([compiler, *COMPILE_FLAGS, *flags, "-o", str(partial), str(KERNEL_SOURCE),
                    *libraries], check=True, capture_output=True, text=True)
    os.replace(partial, library)  # atomic: a concurrent process sees all or nothing
    return library


@functools.cache
def kernel_library(builds: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...] = BUILDS
                   ) -> ctypes.CDLL | None:
    """fused_kernel.c compiled for this machine (built once, then loaded from the cache folder)
    by the first of ``builds`` that builds, or None, with a warning, when none does."""
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    failure = ""
    for flags, libraries in builds:
        try:
            library = _built(compiler, flags, libraries)
            break
        except (OSError, subprocess.CalledProcessError) as e:
            failure = (getattr(e, "stderr", None) or str(e)).strip()
    else:
        warnings.warn(f"{KERNEL_SOURCE.name} could not be compiled ({failure}); the field's "
                      f"float64 answers come from torch (slower)", stacklevel=2)
        return None
    lib = ctypes.CDLL(str(library))
    p = ctypes.c_void_p
    lib.fused_distance_and_gradient.argtypes = [ctypes.c_int] * 4 + [p] * 8 + [
        ctypes.c_double, p, p, p, p]
    lib.fused_distance_and_gradient.restype = None
    return lib


def fused_goal_evaluator(model: GeodesicModel, goal: np.ndarray,
                         library: ctypes.CDLL | None = None) -> Evaluator | None:
    """d(x, goal) [N] and ∇ₓd [N, dim] (float64) of x [N, dim] through the compiled kernel
    (``library``, else ``kernel_library()``), the weights frozen as they are now; None for a
    model this does not cover, or without a C compiler."""
    w = fold(model, goal)
    lib = (library or kernel_library()) if w is not None else None
    if lib is None:
        return None
    layers, width = w.hidden.shape[:2]
    dim = len(w.goal)
    weights = [a.ctypes.data for a in (w.goal, w.first, w.bias, w.hidden, w.hidden_t,
                                       w.hidden_bias, w.head)]
    back = w.back.ctypes.data
    kernel = lib.fused_distance_and_gradient

    def evaluate(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = np.ascontiguousarray(x, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != dim:
            raise ValueError(f"x of shape {x.shape}: expected [N, {dim}]")
        d, g = np.empty(len(x)), np.empty_like(x)
        scratch = np.empty((layers + 4) * 2 * width)  # per call: ctypes releases the GIL
        kernel(len(x), dim, layers, width, x.ctypes.data, *weights, w.head_bias, back,
               d.ctypes.data, g.ctypes.data, scratch.ctypes.data)
        return d, g

    return evaluate  # its closure holds w: the arrays the kernel reads stay alive


def _gelu_and_slope(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """GELU(a) = a Φ(a) and GELU'(a) = Φ(a) + a φ(a) (exact, erf), elementwise."""
    cdf = 0.5 * (1.0 + erf(a * _INV_SQRT2))
    return a * cdf, cdf + a * _INV_SQRT_2PI * np.exp(-0.5 * a * a)


def numpy_goal_evaluator(model: GeodesicModel, goal: np.ndarray) -> Evaluator | None:
    """``fused_goal_evaluator`` in plain numpy (the reference; slower), or None."""
    w = fold(model, goal)
    if w is None:
        return None
    width = len(w.head)

    def evaluate(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(x)
        h, slope = _gelu_and_slope((x @ w.first + w.bias).reshape(2 * n, width))
        slopes = [slope]
        for w_t, b in zip(w.hidden_t, w.hidden_bias, strict=True):
            step, s = _gelu_and_slope(h @ w_t + b)
            h = h + step
            slopes.append(s)
        o = h @ w.head + w.head_bias
        value = np.logaddexp(0.0, o)  # SoftPlus
        e = (1.0 / (1.0 + np.exp(-o)))[:, None] * w.head  # ∂f/∂h after the last block
        for k in range(len(slopes) - 1, 0, -1):
            e = e + (e * slopes[k]) @ w.hidden[k - 1]
        tau = 0.5 * value.reshape(n, 2).sum(1)
        grad_tau = (e * slopes[0]).reshape(n, 2 * width) @ w.back
        diff = x - w.goal
        r = np.linalg.norm(diff, axis=1)
        unit = diff / np.where(r > 0, r, 1.0)[:, None]
        return r * (1.0 + tau), unit * (1.0 + tau)[:, None] + r[:, None] * grad_tau

    return evaluate
