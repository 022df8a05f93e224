<?xml version="1.0" encoding="UTF-8" standalone="no" ?>
<package format="1" xmlns="https://wiki.freecad.org/Package_Metadata">
  <name>Anisomesh</name>
  <description>Guaranteed-quality anisotropic triangle meshes of sketches (anisotropic Voronoi refinement with exact curves) as FEM mesh objects: boundary layers, second-order nodes on the curves.</description>
  <version>0.1.0</version>
  <date>2026-12-13</date>
  <maintainer email="anisomesh@example.org">anisomesh developers</maintainer>
  <license file="LICENSE">LGPL-2.1-or-later</license>
  <url type="repository" branch="main">https://github.com/anisomesh/anisomesh</url>
  <icon>resources/icons/anisomesh.svg</icon>
  <freecadmin>0.20.0</freecadmin>
  <depend>numpy</depend>
  <depend>scipy</depend>
  <depend>shapely</depend>
  <content>
    <workbench>
      <name>Anisomesh</name>
      <classname>AnisomeshWorkbench</classname>
      <subdirectory>./</subdirectory>
      <icon>resources/icons/anisomesh.svg</icon>
      <freecadmin>0.20.0</freecadmin>
      <tag>FEM</tag>
      <tag>mesh</tag>
    </workbench>
  </content>
</package>
