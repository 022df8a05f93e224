<?xml version="1.0" encoding="UTF-8" standalone="no" ?>
<package format="1" xmlns="https://wiki.freecad.org/Package_Metadata">
  <name>Anisomesh</name>
  <description>Guaranteed-quality anisotropic triangle meshes of sketches (anisotropic Voronoi refinement with exact curves) as FEM mesh objects: boundary layers, second-order nodes on the curves.</description>
  <version>0.1.0</version>
  <date>2026-12-17</date>
  <maintainer email="anisomesh@users.noreply.github.com">anisomesh developers</maintainer>
  <license file="LICENSE">LGPL-2.1-or-later</license>
  <url type="repository" branch="main">https://github.com/anisomesh/anisomesh</url>
  <url type="readme">https://github.com/anisomesh/anisomesh/blob/main/README.md</url>
  <icon>anisomesh/freecad/resources/icons/anisomesh.svg</icon>
  <freecadmin>0.20.0</freecadmin>
  <depend>FEM</depend>
  <depend>Sketcher</depend>
  <depend type="python">numpy</depend>
  <depend type="python">scipy</depend>
  <depend type="python">shapely</depend>
  <depend type="python" optional="true">matplotlib</depend>
  <content>
    <workbench>
      <name>Anisomesh</name>
      <classname>AnisomeshWorkbench</classname>
      <subdirectory>./</subdirectory>
      <icon>anisomesh/freecad/resources/icons/anisomesh.svg</icon>
      <freecadmin>0.20.0</freecadmin>
      <tag>FEM</tag>
      <tag>mesh</tag>
      <tag>anisotropic</tag>
    </workbench>
  </content>
</package>
