#pragma once
// The paper's mistake classes (section 6, figure 3): the `class` clause of a rule names one.
#include <span>
#include <string_view>

namespace rbs::audit {

struct MistakeClass {
  std::string_view name;         // as written in a rule's `class` clause
  std::string_view description;  // one line
};

// The known classes, in the order reports list them.
std::span<const MistakeClass> MistakeClasses();

// The description of `name`, or an empty view when the class is not a known one.
std::string_view DescribeMistakeClass(std::string_view name);

}  // namespace rbs::audit
