"""The table-balancing DQN's update (Eqs. 5-8) in float64 NumPy, gradients by hand.

Independent of :mod:`hrljax.learners.dqn`: convolutions are loops of image patches
(``im2col``, patches flattened in (row, column, channel) order), the backward pass is
written out layer by layer (ReLU, dense, convolution as patches times a matrix and its
scatter back), and no JAX is used. Weights are dicts like the JAX learner's
(``{"conv1": {"w": HWIO, "b"}, ...}``) so the two can be compared leaf by leaf.
"""

from __future__ import annotations

import numpy as np

LAYERS = (("conv1", 4), ("conv2", 2))  # (name, stride)


def im2col(x, k, s):
    """Patches of an HWC image: array [rows, cols, k*k*C] in (dy, dx, c) order."""
    rows, cols = (x.shape[0] - k) // s + 1, (x.shape[1] - k) // s + 1
    out = np.empty((rows, cols, k * k * x.shape[2]))
    for i in range(rows):
        for j in range(cols):
            out[i, j] = x[i * s:i * s + k, j * s:j * s + k, :].reshape(-1)
    return out


def col2im(dcols, shape, k, s):
    """The adjoint of :func:`im2col`: patch gradients summed back into an image."""
    dx = np.zeros(shape)
    rows, cols = dcols.shape[:2]
    for i in range(rows):
        for j in range(cols):
            dx[i * s:i * s + k, j * s:j * s + k, :] += dcols[i, j].reshape(k, k, shape[2])
    return dx


def forward(params, x):
    """Q-values and the intermediates the backward pass needs."""
    cache = []
    h = np.asarray(x, np.float64)
    for name, s in LAYERS:
        w, b = params[name]["w"], params[name]["b"]
        k = w.shape[0]
        cols = im2col(h, k, s)
        z = cols @ w.reshape(-1, w.shape[-1]) + b
        cache.append((name, h.shape, cols, z, k, s))
        h = np.maximum(z, 0.0)
    flat = h.reshape(-1)
    zd = flat @ params["dense"]["w"] + params["dense"]["b"]
    hd = np.maximum(zd, 0.0)
    q = hd @ params["out"]["w"] + params["out"]["b"]
    return q, (cache, h.shape, flat, zd, hd)


def grad_q(params, x, action):
    """d Q(x, action) / d params, by hand."""
    q, (cache, conv_shape, flat, zd, hd) = forward(params, x)
    g = {name: {} for name in params}
    dq = np.zeros_like(q)
    dq[action] = 1.0
    g["out"]["w"] = np.outer(hd, dq)
    g["out"]["b"] = dq
    dzd = (params["out"]["w"] @ dq) * (zd > 0)
    g["dense"]["w"] = np.outer(flat, dzd)
    g["dense"]["b"] = dzd
    dh = (params["dense"]["w"] @ dzd).reshape(conv_shape)
    for name, in_shape, cols, z, k, s in reversed(cache):
        dz = dh * (z > 0)
        w = params[name]["w"]
        g[name]["w"] = np.einsum("ijp,ijo->po", cols, dz).reshape(w.shape)
        g[name]["b"] = dz.sum(axis=(0, 1))
        dh = col2im(dz @ w.reshape(-1, w.shape[-1]).T, in_shape, k, s)
    return q, g


class DQNNumpy:
    """Main and target weights (float64) and the paper's online update."""

    def __init__(self, params, alpha, gamma, clip, target_every):
        cast = lambda p: {n: {k: np.array(v, np.float64) for k, v in layer.items()} for n, layer in p.items()}
        self.params, self.target = cast(params), cast(params)
        self.alpha, self.gamma, self.clip, self.target_every = float(alpha), float(gamma), float(clip), int(target_every)

    def q(self, x):
        return forward(self.params, x)[0]

    def update(self, obs, action, reward, next_obs, terminal):
        """Eqs. 5-8 for one transition; returns J (Eq. 5)."""
        y = reward if terminal else reward + self.gamma * forward(self.target, next_obs)[0].max()  # Eq. 6
        q, g = grad_q(self.params, obs, action)
        err = y - q[action]
        grads = {n: {k: -err * v for k, v in layer.items()} for n, layer in g.items()}  # dJ = -(y - Q) dQ
        norm = np.sqrt(sum(float(np.sum(v * v)) for layer in grads.values() for v in layer.values()))
        scale = self.clip / norm if norm >= self.clip else 1.0  # Eq. 7
        for n, layer in grads.items():
            for k, v in layer.items():
                self.params[n][k] = self.params[n][k] - self.alpha * scale * v  # Eq. 8
        return 0.5 * err * err

    def end_episode(self, index):
        """The target network copies the main one after every ``target_every``-th episode."""
        if (index + 1) % self.target_every == 0:
            self.target = {n: {k: v.copy() for k, v in layer.items()} for n, layer in self.params.items()}
