#pragma once
// Just enough DBC reading for config validation: which signals (SG_) each message (BO_) defines.
#include <istream>
#include <map>
#include <set>
#include <sstream>
#include <string>

namespace liwo::daemon {

using DbcNames = std::map<std::string, std::set<std::string>>;  // message name -> signal names

inline DbcNames scanDbcNames(std::istream& in) {
  DbcNames names;
  std::string line, current;
  while (std::getline(in, line)) {
    std::istringstream words(line);
    std::string tag;
    words >> tag;
    if (tag == "BO_") {  // BO_ <id> <Name>: <dlc> <sender>
      std::string id, name;
      words >> id >> name;
      if (!name.empty() && name.back() == ':') name.pop_back();
      current = name;
      if (!current.empty()) names[current];
    } else if (tag == "SG_" && !current.empty()) {  // SG_ <Name> [mux] : ...
      std::string name;
      words >> name;
      if (!name.empty()) names[current].insert(name);
    } else if (!tag.empty() && tag != "SG_") {
      current.clear();  // signals belong only to the message block right above them
    }
  }
  return names;
}

}  // namespace liwo::daemon
