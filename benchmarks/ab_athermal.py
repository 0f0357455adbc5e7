"""The athermal bench_core scene with the near list off and on, against the lean hand kernel's
two fastest variants, interleaved in one process (15 rounds of 3000 steps at N = 1000):

    python benchmarks/ab_athermal.py

Prints the positions' largest difference after 300 steps (0.0: the same sums), then one JSON
line: ns per particle-step (medians) and the medians over rounds of hand time / framework time.
"""
import os, sys, time, json
os.environ["NUMBA_NUM_THREADS"]="1"
sys.path.insert(0,'benchmarks')
import numpy as np
from bench_core import Hand, scene
from rheosim.runtime.simulation import Simulation, initial_state
from rheosim.scene.specs import parse_scene
n=1000
for noise in ["none"]:
    st0=initial_state(parse_scene(scene(n,"none")))
    sims={}
    for mode in ["off","on"]:
        spec=scene(n,noise); spec["run"]={**spec["run"],"near_list":mode}
        sim=Simulation(spec,state=st0); sim.run(steps=500,record=False); st=sim.state.copy() if mode=="off" else st
    for mode in ["off","on"]:
        spec=scene(n,noise); spec["run"]={**spec["run"],"near_list":mode}
        sims[mode]=Simulation(spec,state=st)
    hands={k:Hand(sims["off"],st,k) for k in ["lean-branch","lean-rows"]}
    for s in sims.values(): s.run(steps=300)
    for h in hands.values(): h.run(300)
    print({k: float(np.max(np.abs(h.pos-sims["off"].state.positions))) for k,h in hands.items()}, float(np.max(np.abs(sims["on"].state.positions-sims["off"].state.positions))))
    steps=3000; T={k:[] for k in list(sims)+list(hands)}
    for r in range(15):
        for k,s in sims.items():
            t=time.perf_counter(); s.run(steps=steps); T[k].append(time.perf_counter()-t)
        for k,h in hands.items():
            t=time.perf_counter(); h.run(steps); T[k].append(time.perf_counter()-t)
    med={k: round(float(np.median(v))/steps/n*1e9,2) for k,v in T.items()}
    rat={f"{k}/near-{m}": round(float(np.median(np.array(T[k])/np.array(T[m]))),3) for k in hands for m in sims}
    print(json.dumps({"noise":noise,"ns":med,"hand_over_framework":rat,"load":os.getloadavg()[0]}))
