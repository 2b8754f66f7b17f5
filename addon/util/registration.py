"""One way to register a module's Blender classes, properties and menu entries.

``register, unregister = registrar(CLASSES, menus={"TOPBAR_MT_render": draw})``
gives the two functions a module exports: classes are registered in order and
unregistered in reverse; properties on Blender types are set after the classes and
deleted before them; menu draw functions are appended last and removed first. A
step that fails undoes the ones before it, so a module is either wholly registered
or not at all.
"""


def registrar(classes, menus=None, properties=None):
    """``(register, unregister)`` for ``classes`` (a tuple, or a callable giving one
    when the classes are made at register time), ``properties`` (a callable giving
    ``{(Blender type name, attribute): property}``, called after the classes are
    registered) and ``menus`` (``{menu type name: draw function}``)."""
    menus = dict(menus or {})
    done = []      # registered classes, in order
    props = []     # (type, attribute) set
    drawn = []     # (menu, draw) appended

    def register():
        import bpy

        try:
            for cls in (classes() if callable(classes) else classes):
                bpy.utils.register_class(cls)
                done.append(cls)
            for (owner, attr), prop in (properties() if properties else {}).items():
                setattr(getattr(bpy.types, owner), attr, prop)
                props.append((owner, attr))
            for menu, draw in menus.items():
                getattr(bpy.types, menu).append(draw)
                drawn.append((menu, draw))
        except Exception:
            unregister()
            raise

    def unregister():
        import bpy

        while drawn:
            menu, draw = drawn.pop()
            getattr(bpy.types, menu).remove(draw)
        while props:
            owner, attr = props.pop()
            if hasattr(getattr(bpy.types, owner), attr):
                delattr(getattr(bpy.types, owner), attr)
        while done:
            cls = done.pop()
            if getattr(cls, "is_registered", True):
                bpy.utils.unregister_class(cls)

    return register, unregister
