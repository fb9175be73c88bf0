#include "results_writer.h"
#include "errors.h"
#include "equilibrium.h"

#include <dolfinx/common/Timer.h>
#include <dolfinx/fem/utils.h>
#include <dolfinx/io/XDMFFile.h>
#include <cerrno>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#ifndef HOPPER_SCRIPTS_DIR
#define HOPPER_SCRIPTS_DIR "scripts"
#endif

extern char** environ;

namespace hopper
{
namespace fs = std::filesystem;

namespace
{
std::string broadcast_string(MPI_Comm comm, std::string s)
{
  int n = static_cast<int>(s.size());
  MPI_Bcast(&n, 1, MPI_INT, 0, comm);
  s.resize(n);
  MPI_Bcast(s.data(), n, MPI_CHAR, 0, comm);
  return s;
}
} // namespace

namespace
{
fs::path normalised(const fs::path& p)
{
  fs::path n = fs::absolute(p).lexically_normal();
  if (n.filename().empty() and n.has_parent_path() and n != n.root_path())
    n = n.parent_path(); // "res/" and "." name the directory itself
  return n;
}

/// An earlier result of hopper: a directory with its summary.json.
bool is_results_directory(const fs::path& p)
{
  return fs::is_directory(p) and fs::is_regular_file(p / "summary.json");
}
} // namespace

fs::path checked_output(const fs::path& out, OutputKind kind, const fs::path& case_file)
{
  const fs::path target = normalised(out);
  auto refuse = [&](const std::string& why)
  { throw InputError("--out " + out.string() + ": " + why); };
  std::error_code ec;
  if (fs::exists(case_file) and fs::equivalent(target, case_file, ec))
    refuse("is the case file itself");
  const fs::path parent = target.parent_path();
  for (fs::path p = parent; !p.empty(); p = p.parent_path())
  {
    if (fs::exists(p) and !fs::is_directory(p))
      refuse(p.string() + " is not a directory");
    if (p == p.root_path())
      break;
  }
  if (kind == OutputKind::mesh_file and target.extension() != ".msh")
    refuse("a mesh file must end in .msh (gmsh chooses the format by the extension)");
  if (!fs::exists(target))
    return target;
  switch (kind)
  {
  case OutputKind::results_directory:
    if (!is_results_directory(target))
      refuse(std::string(fs::is_directory(target) ? "is a directory" : "is a file")
             + " that is not an earlier result of hopper (no summary.json in it): hopper "
               "replaces only its own results; choose a new --out, or remove it first");
    break;
  case OutputKind::directory:
    if (!fs::is_directory(target))
      refuse("exists and is not a directory");
    break;
  case OutputKind::mesh_file:
    if (!fs::is_regular_file(target))
      refuse("exists and is not a file");
    break;
  }
  return target;
}

ResultsDirectory::ResultsDirectory(MPI_Comm comm, const fs::path& target)
    : _comm(comm), _target(normalised(target))
{
  std::string work, error;
  if (dolfinx::MPI::rank(comm) == 0)
  {
    const fs::path parent = _target.parent_path();
    work = (parent / ("." + _target.filename().string() + ".partial-"
                      + std::to_string(getpid())))
               .string();
    std::error_code ec;
    fs::create_directories(parent, ec);
    if (!ec)
      fs::remove_all(work, ec);
    if (!ec)
      fs::create_directories(work, ec);
    if (ec)
      error = "--out " + target.string() + ": cannot create " + work + ": " + ec.message();
  }
  error = broadcast_string(comm, error);
  if (!error.empty())
    throw InputError(error);
  _work = broadcast_string(comm, work);
}

void ResultsDirectory::commit()
{
  MPI_Barrier(_comm);
  if (dolfinx::MPI::rank(_comm) == 0)
  {
    const fs::path old = _target.string() + ".old";
    fs::remove_all(old);
    // Never replace what hopper did not write (checked_output refused it
    // before the run; this holds for every caller).
    if (fs::exists(_target) and !is_results_directory(_target))
      throw std::runtime_error(_target.string() + " appeared during the run and is not a "
                               "result of hopper: the results stay in " + _work.string());
    if (fs::exists(_target))
      fs::rename(_target, old);
    fs::rename(_work, _target);
    fs::remove_all(old);
  }
  MPI_Barrier(_comm);
}

void ResultsDirectory::discard()
{
  if (dolfinx::MPI::rank(_comm) == 0)
    fs::remove_all(_work);
}

FieldWriter::FieldWriter(const HopperModel& model, const fs::path& file)
    : _file(std::make_unique<dolfinx::io::XDMFFile>(model.mesh()->comm(),
                                                    file.string(), "w"))
{
  _file->write_mesh(*model.mesh());
  auto boundary = model.boundary();
  dolfinx::mesh::MeshTags<std::int32_t> tags(
      model.mesh(), boundary->dim(),
      std::vector<std::int32_t>(boundary->indices().begin(), boundary->indices().end()),
      std::vector<std::int32_t>(boundary->values().begin(), boundary->values().end()));
  tags.name = "boundary";
  _file->write_meshtags(tags, "/Xdmf/Domain/Grid[@Name='mesh']/Geometry");
  if (model.degree() > 1)
  {
    auto V1 = std::make_shared<dolfinx::fem::FunctionSpace>(
        dolfinx::fem::create_functionspace(functionspace_form_equilibrium_F_p1,
                                           "u_p1", model.mesh()));
    _u_p1 = std::make_shared<dolfinx::fem::Function<T>>(V1);
    _u_p1->name = "displacement";
    _v_p1 = std::make_shared<dolfinx::fem::Function<T>>(V1);
  }
}

FieldWriter::~FieldWriter() = default;

void FieldWriter::write(const HopperModel& model, double time)
{
  dolfinx::common::Timer timer("hopper: output");
  if (_u_p1)
  {
    _u_p1->interpolate(*model.displacement());
    _file->write_function(*_u_p1, time);
  }
  else
    _file->write_function(*model.displacement(), time);
  const MaterialState& m = model.material();
  for (const dolfinx::fem::Function<T>* f : std::initializer_list<const dolfinx::fem::Function<T>*>{
       model.stress().get(), m.Ex().get(), m.Ey().get(), m.rho().get(),
        model.active_flag().get(), m.s1_hist().get(), m.cohesion().get(), m.K_ratio().get(),
        model.failure().get(), model.sigma_zz().get()})
    _file->write_function(*f, time);
  if (model.plastic())
    for (const auto& f : {model.plastic_strain(), model.yield_flag(), model.plastic_multiplier()})
      _file->write_function(*f, time);
}

void FieldWriter::write_vector(const dolfinx::fem::Function<T>& f, double time)
{
  dolfinx::common::Timer timer("hopper: output");
  if (!_v_p1)
  {
    _file->write_function(f, time);
    return;
  }
  _v_p1->interpolate(f);
  _v_p1->name = f.name;
  _file->write_function(*_v_p1, time);
}

void write_text(const fs::path& file, const std::string& text)
{
  errno = 0;
  std::ofstream out(file, std::ios::binary);
  out << text;
  out.close(); // flushes: a full disk shows here
  if (!out)
    throw std::runtime_error("cannot write " + file.string() + ": "
                             + (errno ? std::strerror(errno) : "write failed"));
}

void write_json(MPI_Comm comm, const nlohmann::json& j, const fs::path& file)
{
  if (dolfinx::MPI::rank(comm) == 0)
    write_text(file, j.dump(2) + "\n");
}

bool draw_pictures(MPI_Comm comm, const std::string& script, const fs::path& dir)
{
  if (dolfinx::MPI::rank(comm) != 0)
    return true;
  const std::string python = "/usr/bin/python3";
  const std::string path = (fs::path(HOPPER_SCRIPTS_DIR) / script).string();
  const std::string where = dir.string();
  std::vector<char*> argv = {const_cast<char*>(python.c_str()), const_cast<char*>(path.c_str()),
                             const_cast<char*>(where.c_str()), nullptr};
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  pid_t pid;
  const int rc = posix_spawn(&pid, python.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0)
    return false;
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR)
      return false;
  return WIFEXITED(status) and WEXITSTATUS(status) == 0;
}

} // namespace hopper
