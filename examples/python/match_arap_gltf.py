"""Two meshes -> shot features -> functional map -> ARAP in-betweens -> one glTF animation."""
import pathlib, sys
import twosquared as tsq

data = pathlib.Path(__file__).resolve().parent.parent / "data"
V0, F0, _ = tsq.read_mesh(data / "bull_s0.off")
V1, F1, _ = tsq.read_mesh(data / "bull_s1.off")
matches = tsq.match(V0, F0, V1, F1, tsq.describe(V0, F0), tsq.describe(V1, F1))
motion = tsq.deform(V0, F0, V1, F1, matches, plugin="ceres_arap")
print(*tsq.export(motion, sys.argv[1] if len(sys.argv) > 1 else "runs/python", plugin="gltf", frames=30))
