// The plugin's tests, run through the installed SDK's harness (the plugin is found via TWOSQ_PLUGIN_PATH).
#include <twosq/testing/conformance.hpp>

using twosq::testing::create;

TEST(HelloIcosphere, HasTheIcosphereVertexCountAndRadius) {
  auto gen = create<twosq::Generator>("hello_icosphere", "{subdivisions: 3, radius: 2.5}");
  twosq::BasicContext context;
  const twosq::Mesh m = gen->generate(context);
  EXPECT_EQ(m.num_vertices(), 10 * 64 + 2);  // 10·4^s + 2
  EXPECT_EQ(m.num_triangles(), 20 * 64);
  for (twosq::Index i = 0; i < m.num_vertices(); ++i) EXPECT_NEAR(m.vertices.row(i).norm(), 2.5, 1e-12);
}

TEST(HelloHeight, IsTheCoordinateAlongTheAxis) {
  auto desc = create<twosq::Descriptor>("hello_height", "{axis: y, normalise: true}");
  twosq::BasicContext context;
  const twosq::Mesh m = twosq::testing::icosphere(1);
  const twosq::Features f = desc->describe(m, context);
  ASSERT_EQ(f.dimension(), 1);
  for (twosq::Index i = 0; i < m.num_vertices(); ++i)  // y ∈ [-1,1] ↦ (y + 1) / 2, float precision
    EXPECT_NEAR(f.values(i, 0), (m.vertices(i, 1) + 1.0) / 2.0, 1e-6);
}

TWOSQ_CONFORMANCE(Hello,
                  twosq::testing::ConformanceCase{
                      .type = "hello_icosphere",
                      .bad_params = {{"{subdivisions: 9}",
                                      "subdivisions = 9 violates the constraint 0 <= subdivisions <= 7"},
                                     {"{radius: 0}", "radius = 0 violates the constraint radius > 0"}}},
                  twosq::testing::ConformanceCase{.type = "hello_height",
                                                  .bad_params = {{"{axis: w}", "'w' is not one of: x, y, z"}}});
