#include "state.hpp"

namespace tumbler {

const char* stage_name(Stage s) {
  switch (s) {
    case Stage::Insert: return "insert";
    case Stage::Settle: return "settle";
    case Stage::Run: return "run";
    case Stage::Done: return "done";
  }
  return "?";
}

void State::resize(int n) {
  species.resize(n, 0);
  for (auto* arr : {&x, &v, &w, &a, &alpha, &shift, &turn, &x_ref, &x_at_build})
    arr->resize(n, Vec3::Zero());
  q.resize(n, Eigen::Quaterniond::Identity());
}

}  // namespace tumbler
