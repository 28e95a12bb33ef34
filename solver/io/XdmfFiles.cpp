#include "solver/io/XdmfFiles.h"

#include <cstdio>

#include "solver/grid/Location.h"

namespace nbflip {
namespace {

/// Text safe inside an XML attribute value.
std::string xmlEscape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", v);
  return text;
}

/// XDMF lists dimensions, origin and spacing slowest axis first: z y x, as the HDF5 datasets.
std::string zyx(const Vec3i& v) {
  return std::to_string(v.z()) + " " + std::to_string(v.y()) + " " + std::to_string(v.x());
}
std::string zyx(const Vec3d& v) {
  return number(v.z()) + " " + number(v.y()) + " " + number(v.x());
}

std::string header(const FrameInfo& info, UpAxis up) {
  return "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n"
         "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n"
         "<Xdmf Version=\"2.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n"
         "  <Information Name=\"up_axis\" Value=\"" +
         std::string(toString(up)) +
         "\"/>\n"
         "  <Information Name=\"scene\" Value=\"" +
         xmlEscape(info.sceneName) + "\"/>\n  <Domain>\n";
}

const char* kFooter = "  </Domain>\n</Xdmf>\n";

std::string dataItem(const std::string& dims, const std::string& type, int precision,
                     const std::string& h5Name, const std::string& dataset) {
  return "<DataItem Dimensions=\"" + dims + "\" NumberType=\"" + type + "\" Precision=\"" +
         std::to_string(precision) + "\" Format=\"HDF\">" + xmlEscape(h5Name) + ":" + dataset +
         "</DataItem>";
}

std::string timeElement(const FrameInfo& info) {
  return "      <Time Value=\"" + number(info.time) + "\"/>\n";
}

/// A uniform grid whose points are the samples at `loc`: the lattice of that location.
std::string latticeGrid(const std::string& name, const GridGeometry& g, Location loc,
                        const FrameInfo& info, const std::string& attributes) {
  const Vec3i points = storageDims(loc, g.cells);
  const Vec3d origin = g.origin + g.h * sampleOffset(loc);
  return "      <Grid Name=\"" + name + "\" GridType=\"Uniform\">\n  " + timeElement(info) +
         "        <Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"" + zyx(points) +
         "\"/>\n"
         "        <Geometry GeometryType=\"ORIGIN_DXDYDZ\">\n"
         "          <DataItem Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" "
         "Format=\"XML\">" +
         zyx(origin) +
         "</DataItem>\n"
         "          <DataItem Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" "
         "Format=\"XML\">" +
         zyx(Vec3d(g.h, g.h, g.h)) +
         "</DataItem>\n"
         "        </Geometry>\n" +
         attributes + "      </Grid>\n";
}

std::string attribute(const std::string& name, const char* type, const char* center,
                      const std::string& item) {
  return "        <Attribute Name=\"" + name + "\" AttributeType=\"" + type + "\" Center=\"" +
         center + "\">\n          " + item + "\n        </Attribute>\n";
}

}  // namespace

std::string encodeFieldsXdmf(const std::string& h5Name, const FrameInfo& info,
                             const GridGeometry& g, UpAxis up) {
  const std::string cells = zyx(g.cells), nodes = zyx(storageDims(Location::Node, g.cells));
  // The cell data sit on the node lattice's cells; solid_phi on its points.
  std::string out = header(info, up);
  out += "    <Grid Name=\"fields\" GridType=\"Collection\" CollectionType=\"Spatial\">\n";
  out +=
      latticeGrid("cells", g, Location::Node, info,
                  attribute("phi", "Scalar", "Cell", dataItem(cells, "Float", 4, h5Name, "/phi")) +
                      attribute("pressure", "Scalar", "Cell",
                                dataItem(cells, "Float", 4, h5Name, "/pressure")) +
                      attribute("solid_phi", "Scalar", "Node",
                                dataItem(nodes, "Float", 4, h5Name, "/solid_phi")));
  const char* names[3] = {"u", "v", "w"};
  const Location faces[3] = {Location::FaceX, Location::FaceY, Location::FaceZ};
  for (int a = 0; a < 3; ++a) {
    const std::string dims = zyx(storageDims(faces[a], g.cells));
    out += latticeGrid(
        names[a], g, faces[a], info,
        attribute(names[a], "Scalar", "Node",
                  dataItem(dims, "Float", 4, h5Name, std::string("/velocity/") + names[a])));
  }
  out += "    </Grid>\n";
  return out + kFooter;
}

std::string encodeParticlesXdmf(const std::string& h5Name, const FrameInfo& info, std::size_t count,
                                UpAxis up) {
  const std::string n = std::to_string(count), rows = n + " 3";
  std::string out = header(info, up);
  out += "    <Grid Name=\"particles\" GridType=\"Uniform\">\n" + timeElement(info) +
         "      <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" + n +
         "\" NodesPerElement=\"1\"/>\n"
         "      <Geometry GeometryType=\"XYZ\">\n        " +
         dataItem(rows, "Float", 4, h5Name, "/position") + "\n      </Geometry>\n";
  out += attribute("velocity", "Vector", "Node", dataItem(rows, "Float", 4, h5Name, "/velocity"));
  out += attribute("id", "Scalar", "Node", dataItem(n, "UInt", 8, h5Name, "/id"));
  out += "    </Grid>\n";
  return out + kFooter;
}

}  // namespace nbflip
