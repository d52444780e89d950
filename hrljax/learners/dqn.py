"""The DQN of the table-balancing paper (Kim, Kim and Kang 2023, Sec. 3, Figs. 2 and 5).

A main network Q(s, .; theta) and a target network Q(s, .; theta^-) of the same shape
(Sec. 3): the camera image through

    conv 16 channels, 8 x 8, stride 4 -> conv 32 channels, 4 x 4, stride 2
    -> dense 256 -> dense 5 (one Q-value per robot action)

(ReLU after every layer but the last, as in Mnih et al. 2013, the paper's ref. [1], whose
network this is). Actions are epsilon-greedy (Eq. 4): with probability epsilon a uniformly
random action, else argmax_a Q(s, a; theta). Each step learns from its own transition, as
Fig. 5 draws it (there is no replay memory in the paper):

    y_t = r_t                                   if the episode is done at t + 1   (Eq. 6)
          r_t + gamma max_a' Q(s', a'; theta^-)  otherwise
    J(theta_t) = 1/2 (y_t - Q(s_t, a_t; theta_t))^2                               (Eq. 5)
    g_t = grad J, rescaled to norm ``clip`` if its norm is larger                 (Eq. 7)
    theta_{t+1} = theta_t - alpha g_t                                            (Eq. 8)

and the target network copies the main one every ``target_every`` episodes (the paper:
"Every five episodes (t), the target network is updated in synchrony with the main
network", Sec. 3).

Readings:

* Eq. 6's ``a'`` is the target network's best action (Mnih et al.; the paper's text names
  Q(s', a'; theta^-) as "the future action-value function" of the target network).
* Eq. 7's norm is the global norm over all weights (as optax's ``clip_by_global_norm``);
  the threshold, "the maximum loss limit", is not given: 1.0.
* A time-limit ending (``truncated``) bootstraps; only a balanced table ends an episode.
* Weights start LeCun-normal, biases at zero (the paper does not say; JAX's default).
* Pixels arrive in [0, 1].
* Eq. 4's ties ("one of them is chosen at random") go to the first of the tied actions:
  two float32 outputs of the network are practically never equal (an all-dead ReLU layer
  would make them so, and such a network has learnt nothing under either rule).

Convolutions are written as patches times a matrix (patches cut from the image by slicing,
:func:`image_patches`, then a matrix product). Under ``vmap`` over runs, each run having
its own weights, this is a batched matrix product, twice as fast on the CPU as XLA's
grouped convolution, which is what ``vmap`` makes of ``lax.conv_general_dilated`` with
batched kernels. All products are at full float32 precision (``Precision.HIGHEST``): TF32
on a GPU would change what a DQN learns (DESIGN.md, sharp edges), so the GPU computes what
the CPU does.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct
from jax import lax

from hrljax.core.errors import SpecError
from hrljax.core.numerics import pairwise_sum
from hrljax.core.registry import register
from hrljax.core.settings import Float, Int, Prob, Schema
from hrljax.core.types import EnvSpec, Learner, MetricSpec, Transition
from hrljax.core.tree import tree_where

HIGHEST = lax.Precision.HIGHEST
LAYERS = (("conv1", 8, 4), ("conv2", 4, 2))  # (name, kernel, stride), Sec. 3


@struct.dataclass
class DQNState:
    params: dict  # theta: {"conv1": {"w", "b"}, "conv2": ..., "dense": ..., "out": ...}
    target: dict  # theta^-
    loss_sum: jax.Array  # f32: sum of J over this episode's updates
    loss_n: jax.Array  # f32: updates made this episode


def conv_out(size: int, kernel: int, stride: int) -> int:
    """Output length of a VALID convolution."""
    return (size - kernel) // stride + 1


def feature_size(obs_shape, widths) -> int:
    """Length of the flattened output of the two convolutions."""
    rows, cols = obs_shape[:2]
    for _, k, s in LAYERS:
        rows, cols = conv_out(rows, k, s), conv_out(cols, k, s)
    if rows < 1 or cols < 1:
        raise SpecError(f"dqn: an image of {obs_shape[0]} x {obs_shape[1]} is too small for the 8x8/4 and 4x4/2 "
                        "convolutions (at least 36 x 36)")
    return rows * cols * widths[1]


def init_network(key, obs_shape, num_actions: int, widths=(16, 32, 256)):
    """LeCun-normal weights, zero biases; convolution kernels are HWIO."""
    c1, c2, hidden = widths
    (_, k1, _), (_, k2, _) = LAYERS
    shapes = {
        "conv1": (k1, k1, obs_shape[2], c1),
        "conv2": (k2, k2, c1, c2),
        "dense": (feature_size(obs_shape, widths), hidden),
        "out": (hidden, num_actions),
    }
    init = jax.nn.initializers.lecun_normal()
    ks = jax.random.split(key, len(shapes))
    return {name: {"w": init(k, shape, jnp.float32), "b": jnp.zeros(shape[-1], jnp.float32)}
            for k, (name, shape) in zip(ks, shapes.items())}


def image_patches(x, k: int, s: int):
    """The k x k patches of an HWC image at stride s, for kernels twice their stride (both of
    the paper's layers): ``[rows, cols, C * k * k]``, features ordered (c, kh, kw), equal to
    ``lax.conv_general_dilated_patches`` (tested). The image is cut into s x s tiles and a
    patch is 2 x 2 tiles, so this is slicing alone; the library function computes them as a
    convolution with an identity kernel, which cost more than the layer itself."""
    if k != 2 * s:
        raise ValueError(f"image_patches: kernel {k} is not twice the stride {s}")
    rows, cols, c = x.shape
    oh, ow = conv_out(rows, k, s), conv_out(cols, k, s)
    tiles = x[: s * (oh + 1), : s * (ow + 1)].reshape(oh + 1, s, ow + 1, s, c)  # [tile row, r, tile col, q, c]
    # patch (i, j) at (kh, kw) = (a s + r, b s + q) is pixel (r, q) of tile (i + a, j + b)
    p = jnp.stack([jnp.stack([tiles[a:a + oh, :, b:b + ow] for b in (0, 1)], axis=3) for a in (0, 1)], axis=1)
    return p.transpose(0, 3, 6, 1, 2, 4, 5).reshape(oh, ow, c * k * k)  # [oh, a, r, ow, b, q, c] -> (c, kh, kw)


def conv(x, w, b, stride: int):
    """VALID convolution of an HWC image with an HWIO kernel and a bias, as patches times a
    matrix. The bias is the matrix's last row against a column of ones, so that its
    gradient, a sum over every output position, is a matrix product too: a broadcast add
    would make it a reduction whose order XLA picks by batch size (core/numerics.py)."""
    kh, kw, ci, co = w.shape
    patches = image_patches(x, kh, stride)
    patches = jnp.concatenate([patches, jnp.ones(patches.shape[:2] + (1,), patches.dtype)], axis=-1)
    matrix = jnp.concatenate([jnp.transpose(w, (2, 0, 1, 3)).reshape(ci * kh * kw, co), b[None]], axis=0)
    return jnp.matmul(patches, matrix, precision=HIGHEST)


def q_values(params, obs):
    """Q(s, .; params) for one image ``obs`` (f32[rows, cols, C] in [0, 1])."""
    h = obs
    for name, _, stride in LAYERS:
        h = jax.nn.relu(conv(h, params[name]["w"], params[name]["b"], stride))
    h = jax.nn.relu(jnp.matmul(h.reshape(-1), params["dense"]["w"], precision=HIGHEST) + params["dense"]["b"])
    return jnp.matmul(h, params["out"]["w"], precision=HIGHEST) + params["out"]["b"]


def td_target(target, tr: Transition, gamma):
    """Eq. 6."""
    return tr.reward + jnp.where(tr.terminal, 0.0, gamma * jnp.max(q_values(target, tr.next_obs)))


def loss(params, obs, action, y):
    """Eq. 5: J = 1/2 (y - Q(s, a; theta))^2."""
    return 0.5 * (y - q_values(params, obs)[action]) ** 2


def clip_by_norm(grads, threshold):
    """Eq. 7: the gradient rescaled to norm ``threshold`` when its global norm is at least
    that (as optax's ``clip_by_global_norm``, with the sum of squares in a fixed order)."""
    norm = jnp.sqrt(sum(pairwise_sum(g * g) for g in jax.tree.leaves(grads)))
    scale = jnp.where(norm >= threshold, threshold / jnp.maximum(norm, 1e-30), 1.0)
    return jax.tree.map(lambda g: scale * g, grads)


def dqn_schema() -> Schema:
    src = "table-balancing paper"
    return Schema((
        Float("alpha", 0.005, lo=0.0, hi=1.0, lo_open=True, source=f"{src} Sec. 4.2",
              doc="SGD learning rate of Eq. 8 (the paper's choice; its grid is 0.001-0.009)"),
        Prob("gamma", 0.9, source=f"{src} Sec. 4.2", doc="discount factor of Eq. 6 (grid 0.1-0.9)"),
        Prob("epsilon", 0.1, source=f"{src} Sec. 4.2",
             doc="random-action probability of Eq. 4 (greedy 0, '10-greedy' 0.1, '20-greedy' 0.2)"),
        Float("clip", 1.0, lo=0.0, lo_open=True, source="assumption",
              doc="gradient-norm threshold of Eq. 7 ('the maximum loss limit'; not given)"),
        Int("target_every", 5, lo=1, hi=1_000_000, source="table-balancing paper Sec. 3",
            doc="episodes between copies of the main network into the target network"),
        Int("conv1", 16, lo=1, hi=1024, static=True, source=f"{src} Sec. 3", doc="channels of the first convolution"),
        Int("conv2", 32, lo=1, hi=1024, static=True, source=f"{src} Sec. 3", doc="channels of the second convolution"),
        Int("hidden", 256, lo=1, hi=65536, static=True, source=f"{src} Sec. 3", doc="units of the dense layer"),
    ))


@register
class DQN(Learner):
    """The table-balancing DQN (module docstring)."""

    name = "dqn"
    schema = dqn_schema()
    acts_after_update = True  # Fig. 5: the next image goes to the network just updated
    summary = "DQN from camera images, online updates, target network (table-balancing paper, Eqs. 4-8)"
    metrics = (MetricSpec("loss", "episode", "mean of J (Eq. 5) over the episode's updates", "", -1),)

    @property
    def widths(self):
        return tuple(int(self.static[k]) for k in ("conv1", "conv2", "hidden"))

    def init(self, key, spec: EnvSpec, hp) -> DQNState:
        if len(spec.obs_shape) != 3:
            raise SpecError("learner dqn needs an environment whose observations are images (rows x cols x channels)")
        params = init_network(key, spec.obs_shape, spec.num_actions, self.widths)
        return DQNState(params=params, target=params, loss_sum=jnp.float32(0.0), loss_n=jnp.float32(0.0))

    def act(self, key, ls: DQNState, obs, mask, hp):
        """Eq. 4: a uniformly random action with probability epsilon, else the best. The random
        action is drawn over all actions: the table's five are always available (an env with
        unavailable actions would need ``mask`` here, as ``greedy`` uses it)."""
        k_explore, k_action = jax.random.split(key)
        best = self.greedy(ls, obs, mask)
        random_action = jax.random.randint(k_action, (), 0, mask.shape[0])
        explore = jax.random.uniform(k_explore) < hp["epsilon"]
        return jnp.where(explore, random_action, best).astype(jnp.int32), ~explore | (random_action == best)

    def greedy(self, ls: DQNState, obs, mask):
        return jnp.argmax(jnp.where(mask, q_values(ls.params, obs), -jnp.inf)).astype(jnp.int32)

    def update(self, ls: DQNState, tr: Transition, hp) -> DQNState:
        """Eqs. 5-8 for one transition; an invalid one changes nothing (its step is alpha * 0)."""
        y = td_target(ls.target, tr, hp["gamma"])
        j, grads = jax.value_and_grad(loss)(ls.params, tr.obs, tr.action, y)
        grads = clip_by_norm(grads, hp["clip"])  # Eq. 7
        step = hp["alpha"] * tr.valid.astype(jnp.float32)
        params = jax.tree.map(lambda p, g: p - step * g, ls.params, grads)  # Eq. 8
        gate = tr.valid.astype(jnp.float32)
        return ls.replace(params=params, loss_sum=ls.loss_sum + gate * j, loss_n=ls.loss_n + gate)

    def begin_episode(self, key, ls: DQNState, ctx, hp):
        return ls.replace(loss_sum=jnp.float32(0.0), loss_n=jnp.float32(0.0))

    def end_episode(self, key, ls: DQNState, ctx, episode_metrics, hp):
        """The episode's mean loss; the target network copies the main one every
        ``target_every`` episodes."""
        sync = (ctx.index + 1) % hp["target_every"] == 0
        mean_loss = ls.loss_sum / jnp.maximum(ls.loss_n, 1.0)
        return ls.replace(target=tree_where(sync, ls.params, ls.target)), {"loss": mean_loss}
