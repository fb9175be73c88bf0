#include "material_state.h"

#include <algorithm>

namespace hopper
{

MaterialState::MaterialState(std::shared_ptr<const dolfinx::fem::FunctionSpace> cells)
{
  auto field = [&](const char* name)
  {
    auto f = std::make_shared<dolfinx::fem::Function<T>>(cells);
    f->name = name; // the name ParaView shows
    return f;
  };
  _rho = field("rho");
  _Ex = field("Ex");
  _Ey = field("Ey");
  _s1_hist = field("s1_hist");
  _cohesion = field("cohesion");
  _K = field("K_ratio");
}

std::int32_t MaterialState::dof(std::int32_t cell) const
{
  return _rho->function_space()->dofmap()->cell_dofs(cell)[0];
}

double MaterialState::value(const Field& f, std::int32_t cell) const
{
  return f->x()->array()[dof(cell)];
}

void MaterialState::set_uniform(double rho, double E)
{
  auto fill = [](dolfinx::fem::Function<T>& f, double v)
  { std::fill(f.x()->mutable_array().begin(), f.x()->mutable_array().end(), v); };
  fill(*_rho, rho);
  fill(*_Ex, E);
  fill(*_Ey, E);
}

void MaterialState::set_cell(std::int32_t cell, double rho, double E)
{
  const std::int32_t d = dof(cell);
  _rho->x()->mutable_array()[d] = rho;
  _Ex->x()->mutable_array()[d] = E;
  _Ey->x()->mutable_array()[d] = E;
}

void MaterialState::set_density(std::int32_t cell, double rho)
{
  _rho->x()->mutable_array()[dof(cell)] = rho;
}

void MaterialState::set_moduli(std::int32_t cell, double Ex, double Ey)
{
  const std::int32_t d = dof(cell);
  _Ex->x()->mutable_array()[d] = Ex;
  _Ey->x()->mutable_array()[d] = Ey;
}

void MaterialState::set_history(std::int32_t cell, double s1_hist, double cohesion)
{
  const std::int32_t d = dof(cell);
  _s1_hist->x()->mutable_array()[d] = s1_hist;
  _cohesion->x()->mutable_array()[d] = cohesion;
}

void MaterialState::scale_moduli(double factor)
{
  for (auto f : {_Ex, _Ey})
    for (auto& v : f->x()->mutable_array())
      v *= factor;
}

} // namespace hopper
