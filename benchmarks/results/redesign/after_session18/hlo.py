import sys, re, collections, math
import jax
sys.path.insert(0, '.')
try:
    from jaxnav.vec import VecEnv
    env = VecEnv.make('wamv'); reset = env.env.reset
except ImportError:
    from jaxnav.env import NavEnv
    env = NavEnv('wamv'); reset = env.reset
params = env.default_params()
n = 4096; num_resets = 256
def run(keys, state):
    def body(carry, k):
        k_a, k_s = jax.random.split(k)
        actions = jax.random.randint(k_a, (n,), 0, 5)
        _, s, reward, _, _, info = env.batch_step(k_s, carry, actions, params, num_resets)
        return s, reward.mean()
    return jax.lax.scan(body, state, keys)
_, state = jax.jit(jax.vmap(reset, (0, None)))(jax.random.split(jax.random.key(0), n), params)
keys = jax.random.split(jax.random.key(1), 20)
txt = jax.jit(run).lower(keys, state).compile().as_text()
open(sys.argv[1], 'w').write(txt)
ops = collections.Counter(re.findall(r'= \S+ (\w[\w-]*)\(', txt))
print({k: ops[k] for k in ['fusion','while','sine','cosine','atan2','sqrt','divide','custom-call','sort','conditional','copy','dynamic-slice','dynamic-update-slice','gather','scatter']})
print('lines', len(txt.splitlines()))
