<?xml version="1.0" encoding="UTF-8" standalone="no" ?>
<package format="1" xmlns="https://wiki.freecad.org/Package_Metadata">
  <name>sizingwb</name>
  <description>Neighborhood-based element sizing control for surface meshing (Owen &amp; Saigal, IMR 1997): smooth sizing functions on CAD faces from boundary layers and curvature, shown as overlays, and a triangulator that follows them.</description>
  <version>0.1.0</version>
  <date>2026-12-17</date>
  <maintainer>sizingwb developers</maintainer>
  <license file="LICENSE">LGPL-2.1-or-later</license>
  <icon>resources/icons/sizingwb.svg</icon>
  <freecadmin>0.20</freecadmin>
  <pythonmin>3.8</pythonmin>
  <depend type="python">numpy</depend>
  <content>
    <workbench>
      <name>Sizing</name>
      <classname>SizingWorkbench</classname>
      <subdirectory>./</subdirectory>
      <icon>resources/icons/sizingwb.svg</icon>
      <freecadmin>0.20</freecadmin>
      <tag>meshing</tag>
      <tag>FEM</tag>
    </workbench>
  </content>
</package>
