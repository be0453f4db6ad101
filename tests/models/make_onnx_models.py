#!/usr/bin/python3
"""Small ONNX models whose right answers are known, for the tests of twosquared::onnx and diff3f_onnx.

usage: make_onnx_models.py OUT_DIR

  normals.onnx      input image [1,3,64,64] -> features [1,3,64,64]: a 1x1 convolution, the identity
  normals_dyn.onnx  the same with free height and width ([1,3,h,w])
  constant.onnx     image [1,3,64,64] -> features [1,3,32,32]: zero weights, bias (1, 2, 3), stride 2
  two_maps.onnx     image [1,3,64,64] -> full [1,3,64,64] (identity) and half [1,3,32,32] (2x2 average pool)
  half.onnx         image [1,3,64,64] -> features [1,3,64,64] float16 (the identity, cast)
  flat.onnx         image [1,3,64,64] -> features [1,12288] (a flattened map, not [1,C,h,w])
"""
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

out = sys.argv[1]
os.makedirs(out, exist_ok=True)
F = TensorProto.FLOAT


def save(name, nodes, inputs, outputs, inits):
    graph = helper.make_graph(nodes, name, inputs, outputs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], producer_name="twosquared-tests")
    model.ir_version = 7
    onnx.checker.check_model(model)
    tmp = os.path.join(out, "." + name + ".onnx.tmp")
    onnx.save(model, tmp)
    os.replace(tmp, os.path.join(out, name + ".onnx"))


def image(h=64, w=64):
    return helper.make_tensor_value_info("image", F, [1, 3, h, w])


def conv(name, out, weight, bias, stride=1):
    return (helper.make_node("Conv", ["image", name + "_w", name + "_b"], [out], kernel_shape=[1, 1],
                             strides=[stride, stride]),
            [numpy_helper.from_array(weight.astype(np.float32), name + "_w"),
             numpy_helper.from_array(bias.astype(np.float32), name + "_b")])


eye = np.eye(3).reshape(3, 3, 1, 1)
zero = np.zeros(3)

node, inits = conv("id", "features", eye, zero)
save("normals", [node], [image()], [helper.make_tensor_value_info("features", F, [1, 3, 64, 64])], inits)
save("normals_dyn", [node], [image("h", "w")], [helper.make_tensor_value_info("features", F, [1, 3, "h", "w"])],
     inits)

node, inits = conv("c", "features", np.zeros((3, 3, 1, 1)), np.array([1.0, 2.0, 3.0]), stride=2)
save("constant", [node], [image()], [helper.make_tensor_value_info("features", F, [1, 3, 32, 32])], inits)

node, inits = conv("id", "full", eye, zero)
pool = helper.make_node("AveragePool", ["full"], ["half"], kernel_shape=[2, 2], strides=[2, 2])
save("two_maps", [node, pool], [image()],
     [helper.make_tensor_value_info("full", F, [1, 3, 64, 64]),
      helper.make_tensor_value_info("half", F, [1, 3, 32, 32])], inits)

node, inits = conv("id", "full", eye, zero)
cast = helper.make_node("Cast", ["full"], ["features"], to=TensorProto.FLOAT16)
save("half", [node, cast], [image()], [helper.make_tensor_value_info("features", TensorProto.FLOAT16, [1, 3, 64, 64])],
     inits)

node, inits = conv("id", "full", eye, zero)
flat = helper.make_node("Flatten", ["full"], ["features"], axis=1)
save("flat", [node, flat], [image()], [helper.make_tensor_value_info("features", F, [1, 3 * 64 * 64])], inits)


# Model cards beside the models (relative paths), for the diff3f_onnx tests.
def card(name, model, input_yaml, outputs="[{name: features}]"):
    text = "model: %s.onnx\nname: %s\nlicence: CC0-1.0 (made by the tests)\ninput: %s\noutputs: %s\n" % (
        model, name, input_yaml, outputs)
    tmp = os.path.join(out, "." + name + ".yaml.tmp")
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, os.path.join(out, name + ".yaml"))


normal_input = "{name: image, size: [%d, %d], channels: [normal_x, normal_y, normal_z], mean: [0.5, 0.5, 0.5], " \
               "std: [0.5, 0.5, 0.5]}"
card("normals", "normals", normal_input % (64, 64))          # the identity on n: features = normals
card("normals32", "normals_dyn", normal_input % (32, 32))    # the same, one 32 px view per call
card("constant", "constant", "{name: image, size: [64, 64], channels: [grey, depth, mask]}")
card("two_maps", "two_maps", normal_input % (64, 64), "[{name: full, weight: 1}, {name: half, weight: 0.5}]")
card("wrong_input", "normals", "{name: img, size: [64, 64], channels: [grey, grey, grey]}")


# --- Image-to-3D models (onnx_image_to_3d): a Hunyuan3D-2-shaped pipeline whose result is known in closed form.
# Latents are [1, 4, 8]. conditioner: image [1,3,32,32] -> condition [1,1,3], the mean of each channel.
# denoiser: v = (a(c) - x) / (1 - t) with a(c) = B + W c on every token: Euler from t = 0 over t_i = i/(N-1) lands
#   on a exactly (its last step has length 1 - t), and guidance s gives a_u + s (a_c - a_u) = B + s W c (zeros
#   unconditional). decoder state: the mean over the tokens of latents / scale_factor, [1, 8] = the shape's
#   parameters. query: occupancy logits 10 * (signed distance inside) of a sphere (centre p0..2, radius p3) or a
#   torus (centre p0..2, radii p3 > p4, axis y) at points [1, N, 3] -> [1, N].
def i3d_const(name, array):
    return numpy_helper.from_array(np.asarray(array, dtype=np.float32), name)


def i64(name, values):
    return numpy_helper.from_array(np.asarray(values, dtype=np.int64), name)


I3D_SCALE = 0.5                                            # the card's scale_factor
I3D_SPHERE = np.array([0.1, -0.05, 0.02, 0.6, 0.0, 0.0, 0.0, 0.0])
I3D_TORUS = np.array([0.0, 0.05, -0.03, 0.55, 0.2, 0.0, 0.0, 0.0])
I3D_W = np.zeros((8, 3))
I3D_W[3, 0] = 0.05                                         # the radius grows with the image's mean red
I3D_W[6, 1] = 1.0                                          # an unused channel follows green

save("i3d_conditioner",
     [helper.make_node("ReduceMean", ["image"], ["m"], axes=[2, 3], keepdims=0),
      helper.make_node("Unsqueeze", ["m", "ax1"], ["condition"])],
     [helper.make_tensor_value_info("image", F, [1, 3, 32, 32])],
     [helper.make_tensor_value_info("condition", F, [1, 1, 3])], [i64("ax1", [1])])


def denoiser(name, params):
    save(name,
         [helper.make_node("MatMul", ["condition", "wt"], ["wc"]),
          helper.make_node("Add", ["wc", "b"], ["a"]),
          helper.make_node("Sub", ["a", "latents"], ["d"]),
          helper.make_node("Sub", ["one", "timestep"], ["rest"]),
          helper.make_node("Div", ["d", "rest"], ["velocity"])],
         [helper.make_tensor_value_info("latents", F, [1, 4, 8]), helper.make_tensor_value_info("timestep", F, [1]),
          helper.make_tensor_value_info("condition", F, [1, 1, 3])],
         [helper.make_tensor_value_info("velocity", F, [1, 4, 8])],
         [i3d_const("wt", (I3D_W * I3D_SCALE).T), i3d_const("b", params * I3D_SCALE), i3d_const("one", [1.0])])


denoiser("i3d_denoiser_sphere", I3D_SPHERE)
denoiser("i3d_denoiser_torus", I3D_TORUS)

save("i3d_state", [helper.make_node("ReduceMean", ["latents"], ["state"], axes=[1], keepdims=0)],
     [helper.make_tensor_value_info("latents", F, [1, 4, 8])], [helper.make_tensor_value_info("state", F, [1, 8])], [])


def query(name, torus):
    nodes = [helper.make_node("Slice", ["state", "s0", "s3", "ax1"], ["c2"]),
             helper.make_node("Unsqueeze", ["c2", "ax1"], ["c"]),
             helper.make_node("Sub", ["points", "c"], ["q"]),
             helper.make_node("Slice", ["state", "s3", "s4", "ax1"], ["R"])]
    if not torus:
        nodes += [helper.make_node("Mul", ["q", "q"], ["q2"]),
                  helper.make_node("ReduceSum", ["q2", "ax2"], ["d2"], keepdims=0),
                  helper.make_node("Sqrt", ["d2"], ["d"]),
                  helper.make_node("Sub", ["R", "d"], ["inside"])]
    else:
        nodes += [helper.make_node("Slice", ["state", "s4", "s5", "ax1"], ["r"]),
                  helper.make_node("Mul", ["q", "q"], ["q2"]),
                  helper.make_node("Mul", ["q2", "xz"], ["q2xz"]),
                  helper.make_node("ReduceSum", ["q2xz", "ax2"], ["rho2"], keepdims=0),
                  helper.make_node("Sqrt", ["rho2"], ["rho"]),
                  helper.make_node("Sub", ["rho", "R"], ["u"]),
                  helper.make_node("Mul", ["q2", "yy"], ["q2y"]),
                  helper.make_node("ReduceSum", ["q2y", "ax2"], ["y2"], keepdims=0),
                  helper.make_node("Mul", ["u", "u"], ["u2"]),
                  helper.make_node("Add", ["u2", "y2"], ["t2"]),
                  helper.make_node("Sqrt", ["t2"], ["t"]),
                  helper.make_node("Sub", ["r", "t"], ["inside"])]
    nodes.append(helper.make_node("Mul", ["inside", "ten"], ["logits"]))
    save(name, nodes,
         [helper.make_tensor_value_info("state", F, [1, 8]), helper.make_tensor_value_info("points", F, [1, "n", 3])],
         [helper.make_tensor_value_info("logits", F, [1, "n"])],
         [i64("s0", [0]), i64("s3", [3]), i64("s4", [4]), i64("s5", [5]), i64("ax1", [1]), i64("ax2", [2]),
          i3d_const("ten", [10.0]), i3d_const("xz", [1.0, 0.0, 1.0]), i3d_const("yy", [0.0, 1.0, 0.0])])


query("i3d_query_sphere", False)
query("i3d_query_torus", True)


def i3d_card(name, shape, denoiser_output="velocity"):
    text = """name: %s (test)
licence: CC0-1.0 (made by the tests)
conditioner: {model: i3d_conditioner.onnx, image: image, size: 32, output: condition}
denoiser: {model: i3d_denoiser_%s.onnx, latents: latents, timestep: timestep, condition: condition,
           output: %s, unconditional: zeros}
decoder: {state_model: i3d_state.onnx, latents: latents, state: state, query_model: i3d_query_%s.onnx,
          points: points, logits: logits}
latent_shape: [4, 8]
scale_factor: %r
""" % (name, shape, denoiser_output, shape, I3D_SCALE)
    tmp = os.path.join(out, "." + name + ".yaml.tmp")
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, os.path.join(out, name + ".yaml"))


i3d_card("i3d_sphere", "sphere")
i3d_card("i3d_torus", "torus")
i3d_card("i3d_wrong_output", "sphere", "vel")
