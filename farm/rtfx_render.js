// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco job type "RTFX Render": renders a .blend with only the render passes
// its RTFX effect chain needs and applies the chain, one Flamenco task per chunk
// of frames, by running the RTFX command line inside Blender on each worker:
//
//   blender -b -y FILE.blend --python-expr "<run rtfx.cli>" -- render - --frames A-B -o DIR ...
//
// Every task passes --skip-existing, so a requeued or interrupted task resumes
// where it stopped (RTFX only ever renames finished frames into place).

const RTFX_MODULE_DEFAULT = "bl_ext.user_default.rtfx";

const JOB_TYPE = {
  label: "RTFX Render",
  description: "Render with only the passes the RTFX effect chain needs, then apply it",
  settings: [
    { key: "frames", type: "string", required: true,
      eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
      evalInfo: { showLinkButton: true, description: "Scene frame range" },
      description: "Frames to render. Examples: '47', '1-30', '3, 5-10, 47-327'" },
    { key: "chunk_size", type: "int32", default: 10, propargs: { min: 1 },
      description: "Frames per task", visible: "submission" },
    { key: "afterimage_preroll", type: "int32", default: 0, propargs: { min: 0 },
      visible: "submission",
      description: "Frames rendered before each task's first frame only to build up glare " +
                   "afterimages (not written); 0 when the chain has no afterimage" },
    { key: "render_output_root", type: "string", subtype: "dir_path", required: true,
      visible: "submission", description: "Folder the finished frames are written to" },
    { key: "rtfx_preset", type: "string", subtype: "file_path", default: "",
      visible: "submission",
      description: "Optional RTFX preset file (or shipped preset name); empty: the scene's chain" },
    { key: "rtfx_effects", type: "string", default: "", visible: "submission",
      description: "Optional comma-separated effects to run, e.g. 'glare,dof'" },
    { key: "rtfx_set", type: "string", default: "", visible: "submission",
      description: "Optional settings, space-separated: 'glare.strength=0.6 dof.f_stop=2'" },
    { key: "rtfx_module", type: "string", default: RTFX_MODULE_DEFAULT, visible: "submission",
      description: "Python module of the installed RTFX extension" },
    { key: "blendfile", type: "string", required: true, visible: "web",
      description: "Path of the .blend file to render" },
  ],
};

function compileJob(job) {
  const settings = job.settings;
  for (const task of authorRenderTasks(settings)) {
    job.addTask(task);
  }
}

// The RTFX command-line arguments (after Blender's "--") for one chunk of frames.
function rtfxArgs(settings, chunk) {
  const args = ["render", "-", "--frames", chunk.replace(/\s+/g, ""),
                "-o", settings.render_output_root, "--skip-existing"];
  if (settings.afterimage_preroll > 0) {
    args.push("--afterimage-preroll", String(settings.afterimage_preroll));
  }
  if (settings.rtfx_preset) {
    args.push("--preset", settings.rtfx_preset);
  }
  if (settings.rtfx_effects) {
    args.push("--effects", settings.rtfx_effects);
  }
  for (const item of (settings.rtfx_set || "").split(/\s+/)) {
    if (item) {
      args.push("--set", item);
    }
  }
  return args;
}

function pythonExpr(settings) {
  const module = settings.rtfx_module || RTFX_MODULE_DEFAULT;
  return `import sys, ${module}.cli as c; sys.exit(c.main())`;
}

function authorRenderTasks(settings) {
  const tasks = [];
  for (const chunk of frameChunker(settings.frames, settings.chunk_size)) {
    const task = author.Task(`rtfx-${chunk}`, "blender");
    task.addCommand(author.Command("blender-render", {
      exe: "{blender}",
      exeArgs: "{blenderArgs}",
      argsBefore: [],
      blendfile: settings.blendfile,
      args: ["--python-expr", pythonExpr(settings), "--", ...rtfxArgs(settings, chunk)],
    }));
    tasks.push(task);
  }
  return tasks;
}
