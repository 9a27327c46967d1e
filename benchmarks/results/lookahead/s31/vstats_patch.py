import sys
p=sys.argv[1]+'/jaxnav/evaluator.py'
s=open(p).read()
old='''        closed_world = obstacles
        if check.world in ("truth", "truth_seen", "truth_remembered"):'''
new='''        tv = _at_true_velocities(obstacles, state.sim.world, true_pose, pose)
        def stats(center, vel, tvel, ok):
            near = ok & (jnp.sqrt(jnp.sum((center - pose[:2]) ** 2, -1)) < 20.0)
            err = jnp.sqrt(jnp.sum((vel - tvel) ** 2, -1))
            ts = jnp.sqrt(jnp.sum(tvel ** 2, -1)); ps = jnp.sqrt(jnp.sum(vel ** 2, -1))
            mov = near & (ts > 0.3)
            stat = near & (ts < 0.05)
            return jnp.stack([jnp.sum(mov), jnp.sum(jnp.where(mov, err, 0.)), jnp.sum(mov & (err > 0.25)),
                              jnp.sum(mov & (ps < 0.1)), jnp.sum(stat), jnp.sum(jnp.where(stat, err, 0.)),
                              jnp.sum(stat & (err > 0.25))]).astype(jnp.float32)
        mid = 0.5 * (obstacles.seg_start + obstacles.seg_end)
        vstats = jnp.concatenate([stats(obstacles.circle_center, obstacles.circle_velocity, tv.circle_velocity, obstacles.circle_valid),
            stats(mid, obstacles.seg_velocity, tv.seg_velocity, obstacles.seg_valid)])
        closed_world = obstacles
        if check.world in ("truth", "truth_seen", "truth_remembered"):'''
assert old in s; s=s.replace(old,new)
r=[('''        return tracks, memory, obstacles, closed_world, pose

    def checked_action''','''        return tracks, memory, obstacles, closed_world, pose, vstats

    def checked_action'''),
('''            tracks, memory, obstacles, closed_world, pose = jax.vmap(perceive''','''            tracks, memory, obstacles, closed_world, pose, vstats = jax.vmap(perceive'''),
('''            counts = counts + events.astype(jnp.int32)''','''            counts = counts + events.astype(jnp.int32)
            vacc = vacc + jnp.sum(jnp.where(consulted[:, None], vstats, 0.0), 0)'''),
('''            obs, state, done, t, key, tracks, memory, drift, counts, last = carry''','''            obs, state, done, t, key, tracks, memory, drift, counts, last, vacc = carry'''),
('''            return obs, state, done | terminated | truncated, t + 1, key, tracks, memory, drift, counts, last
''','''            return obs, state, done | terminated | truncated, t + 1, key, tracks, memory, drift, counts, last, vacc
'''),
('''                jnp.zeros((episodes, 2), jnp.float32), counts, counts - 1)
        _, state, _, _, _, _, _, _, counts, last = jax.lax.while_loop(cond, body, init)''','''                jnp.zeros((episodes, 2), jnp.float32), counts, counts - 1, jnp.zeros(14, jnp.float32))
        _, state, _, _, _, _, _, _, counts, last, vacc = jax.lax.while_loop(cond, body, init)
        jax.debug.print("VSTATS circles: moving n {} err {} bad {} static-read {} | static n {} err {} bad {} || VSTATS segments: moving n {} err {} bad {} static-read {} | static n {} err {} bad {}", *vacc)''')]
for a,b in r:
    assert a in s, a; s=s.replace(a,b)
open(p,'w').write(s)
