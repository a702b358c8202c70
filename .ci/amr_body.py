"""The refined solver's walls, inflow and outflow and the body on its finest level on one backend
(`.ci/vulkan` runs it on x64 and on Vulkan, f32, and compares): a sphere in a channel with
no-slip walls on a two-level hierarchy, 20 steps. Usage: amr_body.py ARCH; prints JSON."""
import sys, json, numpy as np, tifish, taichi as ti
tifish.init(arch=sys.argv[1], precision="f32", quiet=True)
from tifish.amr.flow import AMRFlow
from tifish.amr.hierarchy import Hierarchy
from tifish.amr.patch import FinestLevelBody, FinestPatch
from tifish.body.sphere import sphere_cloud
from tifish.flow.boundary import Boundary
from tifish.flow.ib import ImmersedBody
bnd = Boundary.channel(1.0, lateral="noslip")
origin = np.array([-2.0, -1.0, -1.0])
hier = Hierarchy.from_boxes((32, 16, 16), 0.125, [((1.0, 0.5, 0.5), (3.0, 1.5, 1.5))], refine_ratio=2,
                            block=8, periodic=(False,)*3, origin=origin)
f = AMRFlow(hier, ti.f32, 1.0, 0.02, tolerance=1e-3, velocity_scale=1.0, boundary=bnd)
h = hier.finest.h
pos, vol = sphere_cloud(0.3, 0.75 * h)
body = ImmersedBody(pos, vol, iterations=2)
f.forcings.append(FinestLevelBody(body, FinestPatch(f)))
f.set_velocity(lambda X, c, _h: np.full(len(X), 1.0 if c == 0 else 0.0))
for _ in range(20):
    f.step(0.3 * h / 2)
print(json.dumps({"force": body.force.tolist(), "max_div": f.max_divergence() * h,
                  "speed": f.max_speed_sum(), "u_sum": float(sum(u.to_numpy().astype(np.float64).sum() for u in f.levels[1].u))}))
