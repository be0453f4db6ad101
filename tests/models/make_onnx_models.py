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
