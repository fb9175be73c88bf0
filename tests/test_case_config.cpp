// Case and material files: the shipped ones read, and every kind of bad
// value is rejected with a message naming the file, the key and the range.
#include "case_config.h"
#include "config_reader.h"
#include "test_support.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <map>

using namespace hopper;
using ::testing::HasSubstr;

namespace
{
/// Case 1 with `edit` applied to its text, written next to a copy of the
/// material so relative paths resolve.
std::filesystem::path edited_case(const std::string& name, const std::string& from,
                                  const std::string& to, const std::string& from2 = "",
                                  const std::string& to2 = "")
{
  const auto dir = test::scratch_dir(MPI_COMM_SELF, "config_" + name);
  std::filesystem::create_directories(dir / "materials");
  std::filesystem::copy_file(test::source("cases/materials/flour.toml"),
                             dir / "materials/flour.toml");
  std::ifstream in(test::source("cases/case1.toml"));
  std::string text((std::istreambuf_iterator<char>(in)), {});
  for (auto [a, b] : {std::pair{from, to}, std::pair{from2, to2}})
  {
    if (a.empty())
      continue;
    const auto pos = text.find(a);
    if (pos == std::string::npos)
      throw std::runtime_error("test edit not applicable: " + a);
    text.replace(pos, a.size(), b);
  }
  const auto file = dir / "case.toml";
  std::ofstream(file) << text;
  return file;
}

std::string error_of(const std::filesystem::path& file)
{
  try
  {
    read_case(file);
  }
  catch (const InputError& e)
  {
    return e.what();
  }
  return "(no error)";
}
} // namespace

TEST(CaseConfig, ShippedCase1MatchesModel)
{
  const Case c = read_case(test::source("cases/case1.toml"));
  EXPECT_DOUBLE_EQ(c.geometry.width, 0.550);
  EXPECT_DOUBLE_EQ(c.geometry.outlet_width, 0.080);
  EXPECT_NEAR(c.geometry.half_angle_deg(), 44.40, 0.01); // docs/model.md section 2: 44.4, not 45
  EXPECT_DOUBLE_EQ(c.material.rho0, 484.3);
  // rho0 and E0 are consistent with the modulus law: E(rho0) = E0.
  EXPECT_NEAR(c.material.modulus_a * std::exp(c.material.modulus_b * c.material.rho0),
              c.material.E0, 1e-3 * c.material.E0);
  EXPECT_EQ(c.material.shear_test.s1.size(), 5u);
}

TEST(CaseConfig, MaterialVariantsInheritFromBase)
{
  const Material code = read_material(test::source("cases/materials/flour_code.toml"));
  EXPECT_DOUBLE_EQ(code.density_b, 114.54);
  EXPECT_DOUBLE_EQ(code.density_a, 61.266); // from the base
  const Material icpt = read_material(test::source("cases/materials/flour_intercept.toml"));
  EXPECT_DOUBLE_EQ(icpt.c0, 32.5);
  EXPECT_DOUBLE_EQ(icpt.c1, 0.1669);
}

TEST(CaseConfig, OutOfRangeValueNamesFileKeyAndRange)
{
  const std::string e = error_of(
      edited_case("range", "outlet_width = 0.080", "outlet_width = -0.08"));
  EXPECT_THAT(e, HasSubstr("case.toml:"));
  EXPECT_THAT(e, HasSubstr("[geometry] outlet_width = -0.08: must be in (0, 0.55)"));
}

TEST(CaseConfig, OutletWiderThanBinIsRejected)
{
  const std::string e = error_of(
      edited_case("wide", "outlet_width = 0.080", "outlet_width = 0.6"));
  EXPECT_THAT(e, HasSubstr("outlet_width = 0.6: must be in (0, 0.55)"));
}

TEST(CaseConfig, UnknownKeyIsRejected)
{
  const std::string e = error_of(
      edited_case("unknown", "outlet_width = 0.080", "outlet_width = 0.080\noutlet_widht = 1"));
  EXPECT_THAT(e, HasSubstr("[geometry] outlet_widht: unknown key"));
}

TEST(CaseConfig, WrongTypeIsRejected)
{
  const std::string e = error_of(
      edited_case("type", "degree = 1", "degree = \"two\""));
  EXPECT_THAT(e, HasSubstr("[model] degree: is a string; an integer in [1, 2] is required"));
}

TEST(CaseConfig, BadChoiceListsTheChoices)
{
  const std::string e = error_of(
      edited_case("choice", "condition = \"coulomb\"", "condition = \"glue\""));
  EXPECT_THAT(e, HasSubstr("[walls] condition = \"glue\": must be one of \"fixed\", \"slip\", \"coulomb\""));
}

TEST(CaseConfig, MalformedTomlGivesTheLine)
{
  const std::string e = error_of(
      edited_case("malformed", "[geometry]", "[geometry"));
  EXPECT_THAT(e, HasSubstr("case.toml:"));
  EXPECT_THAT(e, HasSubstr("malformed TOML"));
}

TEST(CaseConfig, MissingMaterialFileIsNamed)
{
  const std::string e = error_of(edited_case(
      "nomaterial", "materials/flour.toml", "materials/absent.toml"));
  EXPECT_THAT(e, HasSubstr("absent.toml: file not found"));
}

TEST(CaseConfig, PoissonRatioOfHalfIsRejected)
{
  const auto dir = test::scratch_dir(MPI_COMM_SELF, "config_nu");
  std::ifstream in(test::source("cases/materials/flour.toml"));
  std::string text((std::istreambuf_iterator<char>(in)), {});
  text.replace(text.find("nu = 0.3"), 8, "nu = 0.5");
  std::ofstream(dir / "m.toml") << text;
  try
  {
    read_material(dir / "m.toml");
    FAIL();
  }
  catch (const InputError& e)
  {
    EXPECT_THAT(e.what(), HasSubstr("[elasticity] nu = 0.5: must be in (-1, 0.5)"));
  }
}

TEST(CaseConfig, AnisotropyBeyondPositiveDefinitenessIsRejected)
{
  const std::string e = error_of(edited_case("aniso", "closure = \"isotropic\"",
                                             "closure = \"orthotropic\"",
                                             "max_anisotropy = 5.0", "max_anisotropy = 12.0"));
  EXPECT_THAT(e, HasSubstr("max_anisotropy = 12"));
  EXPECT_THAT(e, HasSubstr("must be < 1/nu^2"));
}

TEST(CaseConfig, CollapseNewtonCapIsReadAndBounded)
{
  const Case c = read_case(edited_case("cap", "max_steps = 500",
                                       "max_steps = 500\nnewton_max_iterations = 300\n"
                                       "retry_stalled_steps = true\nmarginal_factor = 1.3\n"
                                       "tearing = false\nrest_after_collapse = \"continue\""));
  EXPECT_EQ(c.opening.newton_max_iterations, 300);
  EXPECT_FALSE(c.opening.tearing);
  EXPECT_EQ(c.opening.rest_after_collapse, "continue");
  EXPECT_TRUE(c.opening.retry_stalled_steps);
  EXPECT_EQ(c.opening.marginal_factor, 1.3);
  const Case shipped = read_case(test::source("cases/case1.toml"));
  EXPECT_EQ(shipped.opening.newton_max_iterations, kCollapseNewtonCap);
  EXPECT_FALSE(shipped.opening.retry_stalled_steps);
  EXPECT_TRUE(shipped.opening.tearing);
  EXPECT_EQ(shipped.opening.rest_after_collapse, "restart");
  EXPECT_EQ(shipped.opening.apex_rounding, 0.0);
  EXPECT_THAT(error_of(edited_case("rest", "max_steps = 500",
                                   "max_steps = 500\nrest_after_collapse = \"zero\"")),
              HasSubstr("rest_after_collapse"));
  const std::string e = error_of(edited_case("cap_low", "max_steps = 500", "max_steps = 500\nnewton_max_iterations = 2"));
  EXPECT_THAT(e, HasSubstr("newton_max_iterations"));
}

// The static limit beside the search (on by default) and in its place
// (off by default), and an unknown search refused.
TEST(CaseConfig, StaticLimitKeysAreReadAndAnUnknownSearchIsRefused)
{
  const Case c = read_case(edited_case("static", "max_steps = 500",
                                       "max_steps = 500\nstatic_limit = false\n"
                                       "search = \"static_limit\"\nstatic_limit_bracket = false\n"
                                       "static_limit_overrules = false"));
  EXPECT_FALSE(c.opening.static_limit);
  EXPECT_TRUE(c.opening.search_by_static_limit);
  EXPECT_FALSE(c.opening.static_limit_bracket);
  EXPECT_FALSE(c.opening.static_limit_overrules);
  const Case shipped = read_case(test::source("cases/case1_collapse.toml"));
  EXPECT_TRUE(shipped.opening.static_limit);
  EXPECT_FALSE(shipped.opening.search_by_static_limit);
  EXPECT_TRUE(shipped.opening.static_limit_bracket);
  EXPECT_TRUE(shipped.opening.static_limit_overrules);
  EXPECT_THAT(error_of(edited_case("bracket", "max_steps = 500",
                                   "max_steps = 500\nstatic_limit_bracket = 2")),
              HasSubstr("static_limit_bracket"));
  EXPECT_THAT(error_of(edited_case("overrules", "max_steps = 500",
                                   "max_steps = 500\nstatic_limit_overrules = \"yes\"")),
              HasSubstr("static_limit_overrules"));
  EXPECT_THAT(error_of(edited_case("search", "max_steps = 500",
                                   "max_steps = 500\nsearch = \"bisection\"")),
              HasSubstr("search"));
}

TEST(CaseConfig, ApexRoundingIsReadWhereItAppliesAndRefusedElsewhere)
{
  // It rounds the yield surface of the collapse analysis with associated
  // flow and the cut-off at the apex; anywhere else it would be ignored.
  const auto dir = test::scratch_dir(MPI_COMM_SELF, "config_apex_rounding");
  auto collapse_case = [&](const std::string& name, const std::string& extra)
  {
    const auto file = dir / (name + ".toml");
    std::ofstream(file) << "base = \"" << test::source("cases/case1_collapse.toml").string()
                        << "\"\n" << extra;
    return file;
  };
  const Case c = read_case(collapse_case("ok", "[opening]\napex_rounding = 0.2\n"));
  EXPECT_EQ(c.opening.apex_rounding, 0.2);
  EXPECT_THAT(error_of(collapse_case("high", "[opening]\napex_rounding = 0.7\n")),
              HasSubstr("apex_rounding = 0.7"));
  EXPECT_THAT(error_of(collapse_case("material", "[opening]\napex_rounding = 0.2\n"
                                                 "flow_rule = \"material\"\n")),
              HasSubstr("associated"));
  std::ofstream(dir / "weak.toml") << "base = \""
                                   << test::source("cases/materials/flour_intercept.toml").string()
                                   << "\"\n[strength]\ntension_cutoff = 0.5\n";
  EXPECT_THAT(error_of(collapse_case("cutoff", "material = \"" + (dir / "weak.toml").string()
                                                   + "\"\n[opening]\napex_rounding = 0.2\n")),
              HasSubstr("tension cut-off at the apex"));
  EXPECT_THAT(error_of(edited_case("brittle", "max_steps = 500",
                                   "max_steps = 500\napex_rounding = 0.2")),
              HasSubstr("collapse analysis"));
}

TEST(CaseConfig, EveryShippedCaseReads)
{
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(test::source("cases")))
    if (entry.path().extension() == ".toml")
    {
      EXPECT_NO_THROW(read_case(entry.path())) << entry.path();
      ++n;
    }
  EXPECT_GE(n, 14);
}

TEST(CaseConfig, StressRatioBoundBeyondPositiveDefinitenessIsRejected)
{
  // The stress-ratio closure's saturation R stays below the law's limit too.
  const std::string e = error_of(edited_case("aniso_ratio", "closure = \"isotropic\"",
                                             "closure = \"stress_ratio\"",
                                             "max_anisotropy = 5.0", "max_anisotropy = 11.2"));
  EXPECT_THAT(e, HasSubstr("max_anisotropy = 11.2"));
  EXPECT_THAT(e, HasSubstr("must be < 1/nu^2"));
}

namespace
{
/// A case of the given text in a fresh scratch directory (relative names
/// resolve against it); returns its path.
std::filesystem::path scratch_case(const std::string& name, const std::string& text,
                                   const std::string& file = "case.toml")
{
  const auto dir = test::scratch_dir(MPI_COMM_SELF, "config_" + name);
  std::ofstream(dir / file) << text;
  return dir / file;
}

const std::string case1 = test::source("cases/case1.toml").string();
} // namespace

TEST(CaseConfig, PetscOptionsAreNamedWhereTheyAreWritten)
{
  // case1.toml opens [solver.petsc]; this file adds one option to it and
  // overrides another: each is named at its own file and line.
  const auto file = scratch_case("petsc", "base = \"" + case1 + "\"\n[solver.petsc]\n"
                                          "ksp_type = \"gmres\"\nksp_rtol = 1e-8\n");
  const Case c = read_case(file);
  ASSERT_EQ(c.solver.petsc_options.size(), c.solver.petsc_sources.size());
  std::map<std::string, std::string> source;
  for (std::size_t i = 0; i < c.solver.petsc_options.size(); ++i)
    source[c.solver.petsc_options[i].first] = c.solver.petsc_sources[i];
  EXPECT_EQ(source.at("ksp_type"), file.string() + ":3: [solver.petsc] ksp_type");
  EXPECT_EQ(source.at("ksp_rtol"), file.string() + ":4: [solver.petsc] ksp_rtol");
  EXPECT_THAT(source.at("pc_type"), HasSubstr("cases/case1.toml:"));
  // An option the case does not write (a default) has a source too.
  const Case d = read_case(edited_case("petsc_default", "ksp_type = \"preonly\"\n", ""));
  EXPECT_EQ(d.solver.petsc_options.size(), d.solver.petsc_sources.size());

  // A bad entry is blamed on the file that writes it, not on the base.
  const std::string e = error_of(scratch_case(
      "petsc_bad", "base = \"" + case1 + "\"\n[solver.petsc]\npc_type = { a = 1 }\n"));
  EXPECT_THAT(e, HasSubstr("case.toml:3: [solver.petsc] pc_type is a table; a string, "
                           "number or boolean is required"));
  EXPECT_THAT(e, ::testing::Not(HasSubstr("case1.toml")));
}

TEST(CaseConfig, ArrayEntryIsNamedAtItsLine)
{
  const auto dir = test::scratch_dir(MPI_COMM_SELF, "config_array");
  std::ofstream(dir / "m.toml") << "base = \"" << test::source("cases/materials/flour.toml").string()
                                << "\"\n[shear_test]\ns1 = [\n  525.0,\n  -1.0,\n]\n";
  try
  {
    read_material(dir / "m.toml");
    FAIL();
  }
  catch (const InputError& e)
  {
    EXPECT_THAT(e.what(), HasSubstr("m.toml:5: [shear_test] s1: entry 1 = -1: must be in (0, inf]"));
  }
}

TEST(CaseConfig, BaseChainsOfAnyLengthAreFollowedAndCyclesRefused)
{
  const auto dir = test::scratch_dir(MPI_COMM_SELF, "config_chain");
  // A chain of 10 files to case 1: read, and the first file wins.
  for (int i = 0; i < 10; ++i)
    std::ofstream(dir / ("c" + std::to_string(i) + ".toml"))
        << "base = \"" << (i == 9 ? case1 : "c" + std::to_string(i + 1) + ".toml") << "\"\n"
        << "[walls]\nfriction_angle = " << 10 + i << ".0\n";
  EXPECT_DOUBLE_EQ(read_case(dir / "c0.toml").walls.friction_angle, 10.0);
  EXPECT_DOUBLE_EQ(read_case(dir / "c5.toml").walls.friction_angle, 15.0);

  // Close it: c9 -> c3. Read from c0, the loop is c3 .. c9 -> c3.
  std::ofstream(dir / "c9.toml") << "base = \"c3.toml\"\n";
  const std::string e = error_of(dir / "c0.toml");
  EXPECT_THAT(e, HasSubstr("c9.toml:1: base = \"c3.toml\": the base chain comes back to an "
                           "earlier file: c3.toml -> c4.toml -> c5.toml -> c6.toml -> c7.toml "
                           "-> c8.toml -> c9.toml -> c3.toml"));

  // The same file under another name (a symbolic link) is the same file.
  std::ofstream(dir / "self.toml") << "base = \"alias.toml\"\n";
  std::filesystem::create_symlink(dir / "self.toml", dir / "alias.toml");
  EXPECT_THAT(error_of(dir / "self.toml"),
              HasSubstr("base names the file itself (self.toml -> alias.toml)"));

  // A chain longer than 64 distinct files is refused, not followed.
  for (int i = 0; i < 70; ++i)
    std::ofstream(dir / ("l" + std::to_string(i) + ".toml"))
        << "base = \"l" << i + 1 << ".toml\"\n";
  EXPECT_THAT(error_of(dir / "l0.toml"), HasSubstr("the base chain is longer than 64 files"));
}

TEST(CaseConfig, MaxCellsKey)
{
  EXPECT_DOUBLE_EQ(read_case(test::source("cases/case1.toml")).mesh.max_cells, 2e6);
  const Case c = read_case(scratch_case("max_cells", "base = \"" + case1
                                                         + "\"\n[mesh]\nmax_cells = 5e6\n"));
  EXPECT_DOUBLE_EQ(c.mesh.max_cells, 5e6);
  EXPECT_THAT(c.mesh.sources.at("max_cells"), HasSubstr("case.toml:3"));
  EXPECT_THAT(c.mesh.sources.at("height_straight"), HasSubstr("cases/case1.toml:9"));
  EXPECT_THAT(error_of(scratch_case("max_cells_bad", "base = \"" + case1
                                                         + "\"\n[mesh]\nmax_cells = 2e9\n")),
              HasSubstr("[mesh] max_cells = 2e+09: must be in [1, 1e+09]"));
}

TEST(CaseConfig, WallFlowRuleIsReadForCoulombWallsAndRefusedElsewhere)
{
  EXPECT_FALSE(read_case(test::source("cases/case1.toml")).walls.associated_slip);
  const auto ok = edited_case("wall_flow_rule", "flow_rule = \"non_dilating\"",
                              "flow_rule = \"associated\"");
  EXPECT_TRUE(read_case(ok).walls.associated_slip);
  // A fixed or frictionless wall does not slip by Coulomb's law: no rule to set.
  const auto fixed = edited_case("wall_flow_rule_fixed", "condition = \"coulomb\"",
                                 "condition = \"fixed\"", "flow_rule = \"non_dilating\"",
                                 "flow_rule = \"associated\"");
  EXPECT_THAT(error_of(fixed), HasSubstr("flow_rule"));
  EXPECT_THAT(error_of(fixed), HasSubstr("condition = \"coulomb\""));
  EXPECT_THAT(error_of(edited_case("wall_flow_rule_bad", "flow_rule = \"non_dilating\"",
                                   "flow_rule = \"dilating\"")),
              HasSubstr("non_dilating"));
}
