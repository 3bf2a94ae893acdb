"""Renders the permanent volumetric strain of a densifying run's last frame with
ParaView (pvpython): the elements as spheres of their radius, the half with y > 0
cut away (whole elements kept), coloured by `permanent_strain`. Needs a display;
headless, under Xvfb:

    xvfb-run -a pvpython examples/render_permanent_strain.py ./RUN.xdmf OUT.png [LOW HIGH]

RUN.xdmf is the sidecar of a run with the fields "position" and
"permanent_strain" (`dem run SCENE --xdmf`); LOW and HIGH fix the colour range
(default: the frame's).
"""
import sys

from paraview import simple


def main():
    path, out = sys.argv[1], sys.argv[2]
    reader = simple.Xdmf3ReaderT(FileName=[path])
    reader.UpdatePipelineInformation()
    t = reader.TimestepValues[-1]
    reader.UpdatePipeline(t)
    clip = simple.Clip(Input=reader)
    clip.ClipType = "Plane"
    clip.ClipType.Normal = [0.0, -1.0, 0.0]
    clip.Crinkleclip = 1
    spheres = simple.Glyph(Input=clip, GlyphType="Sphere")
    spheres.ScaleArray = ["POINTS", "radius"]
    spheres.ScaleFactor = 2.0  # the glyph is a sphere of diameter 1
    spheres.GlyphMode = "All Points"
    spheres.GlyphType.ThetaResolution = 16
    spheres.GlyphType.PhiResolution = 16
    view = simple.CreateView("RenderView")
    view.ViewSize = [900, 800]
    view.UseColorPaletteForBackground = 0
    view.Background = [1, 1, 1]
    view.OrientationAxesVisibility = 0
    view.ViewTime = t
    shown = simple.Show(spheres, view)
    simple.ColorBy(shown, ("POINTS", "permanent_strain"))
    lut = simple.GetColorTransferFunction("permanent_strain")
    lut.ApplyPreset("Viridis (matplotlib)", True)
    if len(sys.argv) > 4:
        lut.RescaleTransferFunction(float(sys.argv[3]), float(sys.argv[4]))
    else:
        shown.RescaleTransferFunctionToDataRange(False, True)
    bar = simple.GetScalarBar(lut, view)
    bar.Title = "permanent volumetric strain"
    bar.ComponentTitle = ""
    bar.TitleColor = bar.LabelColor = [0, 0, 0]
    bar.RangeLabelFormat = bar.LabelFormat = "%.3f"
    bar.Visibility = 1
    view.CameraPosition = [0, -1, 0]
    view.CameraFocalPoint = [0, 0, 0]
    view.CameraViewUp = [0, 0, 1]
    view.ResetCamera()
    simple.SaveScreenshot(out, view, ImageResolution=[900, 800])
    print(f"{out}: permanent strain at t = {t:.4e} s")


if __name__ == "__main__":
    main()
