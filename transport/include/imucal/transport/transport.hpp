#pragma once
/// imucal::transport: the DDS topics of idl/imucal.idl over Cyclone DDS (docs/dds.md).
#include <imucal/transport/endpoints.hpp>
#include <imucal/transport/error.hpp>
#include <imucal/transport/messages.hpp>
#include <imucal/transport/participant.hpp>
#include <imucal/transport/ros.hpp>
#include <imucal/transport/security.hpp>
