#pragma once
// Inside the state codec (state_file.cpp, state_compact.cpp): the document tree of a state that
// the JSON file and the compact (CBOR) file share, and the atomic write. Not installed.
#include <imucal/service/state_file.hpp>

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <string_view>

namespace imucal::service::detail {

/// The checksum of text: FNV-1a 64 (service::fnv1a64, shard.hpp) as "fnv1a64:0123456789abcdef".
[[nodiscard]] std::string checksumOf(std::string_view text);
/// The tree of sensor i, or why it cannot be written (what the reader would refuse: names the
/// sensor and the field).
[[nodiscard]] Result<nlohmann::json, std::string> sensorDocument(const SensorState& s, std::size_t i);
[[nodiscard]] Result<nlohmann::json, std::string> settingsDocument(const OnlineSettings& s);
/// Why doc is not an object whose "format" is format (the message starts with where).
[[nodiscard]] std::optional<std::string> formatProblem(const nlohmann::json& doc, const char* format,
                                                       const std::string& where);
/// The writer, settings and sensors of a document whose format and checksum were checked; every
/// field checked (the message: where, then the field's path).
[[nodiscard]] Result<ServiceState, std::string> readStateBody(const nlohmann::json& doc, const std::string& where);
/// One sensor's tree (path: its place in messages, e.g. `sensors[3]`).
[[nodiscard]] Result<SensorState, std::string> readSensorDocument(const nlohmann::json& j, const std::string& path);
/// Writes path atomically (path.tmp.XXXXXX, fsync, rename, fsync of the folder); the error says
/// "not saved (the file is left as it was)" and why; no temporary file is left.
[[nodiscard]] std::optional<std::string> writeFileAtomically(const std::string& path, std::string_view body);
/// fsync of the folder holding path (a rename, a new or removed file made durable).
std::optional<std::string> fsyncFolderOf(const std::string& path);

}  // namespace imucal::service::detail
