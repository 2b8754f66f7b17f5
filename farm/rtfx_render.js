// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco job type "RTFX Render": renders a .blend with only the render passes
// its RTFX effect chain needs and applies the chain, one Flamenco task per chunk
// of frames, by running the RTFX command line inside Blender on each worker:
//
//   blender -b -y FILE.blend --python-expr "<run rtfx.cli>" -- render - --frames A-B -o DIR ...
//
// Each submission writes into a fresh folder, ROOT/<job name>/<submission time>, as
// Flamenco's own job types do, so a job submitted again after a change renders
// everything again. With "Resume" on, the tasks write into ROOT itself and pass
// --skip-existing: frames already there are kept (RTFX only ever renames finished
// frames into place, so an existing frame is whole).

const path = require("path");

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
      visible: "submission",
      description: "Base folder: each submission writes into <job name>/<submission time> " +
                   "inside it (with Resume, into the folder itself)" },
    { key: "resume", type: "bool", default: false, visible: "submission",
      description: "Write into the base folder itself and keep the frames already there " +
                   "(--skip-existing), e.g. to finish an interrupted job; off: a fresh folder" },
    { key: "rtfx_scene", type: "string", default: "", eval: "C.scene.name",
      evalInfo: { showLinkButton: true, description: "The scene being submitted" },
      visible: "submission", description: "Scene to render (--scene); empty: the file's active scene" },
    { key: "rtfx_preset", type: "string", subtype: "file_path", default: "",
      visible: "submission",
      description: "Optional RTFX preset file (or shipped preset name); empty: the scene's chain" },
    { key: "rtfx_effects", type: "string", default: "", visible: "submission",
      description: "Optional comma-separated effects to run, e.g. 'glare,dof'" },
    { key: "rtfx_set", type: "string", default: "", visible: "submission",
      description: "Optional settings, space-separated: 'glare.strength=0.6 " +
                   "dof.use_camera=false dof.f_stop=2' (with the scene camera's lens on, " +
                   "the camera's f-stop replaces dof.f_stop)" },
    { key: "rtfx_module", type: "string", default: RTFX_MODULE_DEFAULT, visible: "submission",
      description: "Python module of the installed RTFX extension" },
    { key: "blendfile", type: "string", required: true, visible: "web",
      description: "Path of the .blend file to render" },
  ],
};

function compileJob(job) {
  const settings = job.settings;
  const output = outputFolder(job);
  print("RTFX Render: frames go to", output);
  for (const task of authorRenderTasks(settings, output)) {
    job.addTask(task);
  }
}

// The folder the tasks write into: ROOT/<job name>/<submission time>, or ROOT when
// resuming. Flamenco provides formatTimestampLocal (its own job types name their
// output folders with it); elsewhere the creation time is written out the same way.
function outputFolder(job) {
  const settings = job.settings;
  if (settings.resume) {
    return settings.render_output_root;
  }
  const created = job.created instanceof Date ? job.created : new Date(job.created);
  const stamp = typeof formatTimestampLocal === "function"
    ? formatTimestampLocal(created)
    : created.toISOString().replace(/\.\d+Z$/, "").replace("T", "_").replace(/:/g, "-");
  const name = String(job.name || "job").replace(/[\/\\:*?"<>|]+/g, "_");
  return path.join(settings.render_output_root, name, stamp);
}

// The RTFX command-line arguments (after Blender's "--") for one chunk of frames.
function rtfxArgs(settings, chunk, output) {
  const args = ["render", "-", "--frames", chunk.replace(/\s+/g, ""), "-o", output];
  if (settings.resume) {
    args.push("--skip-existing");
  }
  if (settings.rtfx_scene) {
    args.push("--scene", settings.rtfx_scene);
  }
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

function authorRenderTasks(settings, output) {
  const tasks = [];
  for (const chunk of frameChunker(settings.frames, settings.chunk_size)) {
    const task = author.Task(`rtfx-${chunk}`, "blender");
    task.addCommand(author.Command("blender-render", {
      exe: "{blender}",
      exeArgs: "{blenderArgs}",
      argsBefore: [],
      blendfile: settings.blendfile,
      args: ["--python-expr", pythonExpr(settings), "--", ...rtfxArgs(settings, chunk, output)],
    }));
    tasks.push(task);
  }
  return tasks;
}
