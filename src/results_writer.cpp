#include "results_writer.h"
#include "equilibrium.h"

#include <dolfinx/common/Timer.h>
#include <dolfinx/fem/utils.h>
#include <dolfinx/io/XDMFFile.h>
#include <fstream>
#include <unistd.h>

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

ResultsDirectory::ResultsDirectory(MPI_Comm comm, const fs::path& target)
    : _comm(comm), _target(fs::absolute(target).lexically_normal())
{
  std::string work;
  if (dolfinx::MPI::rank(comm) == 0)
  {
    const fs::path parent = _target.parent_path();
    fs::create_directories(parent);
    work = (parent / ("." + _target.filename().string() + ".partial-"
                      + std::to_string(getpid())))
               .string();
    fs::remove_all(work);
    fs::create_directories(work);
  }
  _work = broadcast_string(comm, work);
}

void ResultsDirectory::commit()
{
  MPI_Barrier(_comm);
  if (dolfinx::MPI::rank(_comm) == 0)
  {
    const fs::path old = _target.string() + ".old";
    fs::remove_all(old);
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
  for (auto f : {model.stress(), model.Ex(), model.Ey(), model.rho(),
                 model.active_flag(), model.s1_hist(), model.cohesion(),
                 model.K_ratio(), model.failure()})
    _file->write_function(*f, time);
}

void write_json(MPI_Comm comm, const nlohmann::json& j, const fs::path& file)
{
  if (dolfinx::MPI::rank(comm) == 0)
  {
    std::ofstream out(file);
    out << j.dump(2) << "\n";
    if (!out)
      throw std::runtime_error(file.string() + ": cannot write");
  }
}

} // namespace hopper
