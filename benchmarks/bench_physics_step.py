import time, numpy as np, mujoco
from mujoco import rollout
from hislo.sims.truck.model import Truck
from hislo.sims.truck.config import TruckConfig
truck = Truck(TruckConfig(strut_model="hydropneumatic"))
m = truck.strut_model
states = m.state(np.linspace(0.55, 1.0, 8), np.array([0,0,0.05,0,0.1,0,0,0.02]))
variants = [m.variant(s) for s in states]
ref = truck.simulate(variants, nthread=2).all_metrics(truck.config.load.window_s)
t0=time.perf_counter(); truck.simulate(variants, nthread=2); base_t = time.perf_counter()-t0
print("base", base_t/8*1e3, "ms/event")
def run(mod):
    joints=[truck.strut_joints(v) for v in variants]
    models=[truck.mj_model(v) for v in variants]
    for mm in models: mod(mm)
    st=np.stack([truck.initial_state(mm,j) for mm,j in zip(models,joints)])
    dt = models[0].opt.timestep; nstep = int(round(truck.duration_s/dt))
    t_s = np.arange(nstep)*dt
    from hislo.sims.truck.hislo_load import bed_force_n
    f = bed_force_n(truck.config.load, t_s, truck.duration_s)
    ctrl = np.broadcast_to(f[None,:,None],(len(models),nstep,1)).copy()
    datas=[mujoco.MjData(models[0]) for _ in range(2)]
    t0=time.perf_counter(); _, sd = rollout.rollout(models, datas, st, ctrl, nstep=nstep); el=time.perf_counter()-t0
    adr = int(models[0].sensor("seat_accel").adr[0])
    acc = sd[:,:,adr:adr+3]-np.array([0,0,9.81])
    from hislo.sims.truck.model import batch_seat_metrics
    met = batch_seat_metrics(acc, 1/dt, truck.config.load.window_s)
    err = {k: float(np.max(np.abs(met[k]/ref[k]-1))) for k in ("rms_vertical","rms_fore_aft","aw_z","aw_x","vdv_z")}
    return el/8*1e3, err
def euler(mm): mm.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
def dt25(mm): mm.opt.timestep = 0.0025
def dt25e(mm): euler(mm); dt25(mm)
def rk4(mm): mm.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4; mm.opt.timestep=0.0025
def iters(mm): mm.opt.iterations = 10; mm.opt.ls_iterations = 10
for name, mod in [("same", lambda mm: None), ("euler", euler), ("dt2.5", dt25), ("euler dt2.5", dt25e), ("iters10", iters)]:
    print(name, run(mod))
