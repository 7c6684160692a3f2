"""Every USD name the package reads or writes, in one place (SPEC §2 and §5).

Other tools rely on these names: never spell one of them anywhere else.
"""

# Schemas ---------------------------------------------------------------------------------------
PLUGIN_NAME = "usdHairField"          # "Name" of the plugin in plugInfo.json
HAIR_FIELD_API = "HairFieldAPI"
HAIR_FIELD_API_TYPE = "UsdHairFieldHairFieldAPI"
REGION_API = "HairFieldRegionAPI"
REGION_API_TYPE = "UsdHairFieldHairFieldRegionAPI"
HAIR_TYPE_API = "HairTypeAPI"
HAIR_TYPE_API_TYPE = "UsdHairFieldHairTypeAPI"

# HairFieldAPI properties on the Mesh ---------------------------------------------------------------
VERTEX_CONSTRAINT = "primvars:hairfield:vertexConstraint"   # float[], vertex
EDGE_CONSTRAINT = "primvars:hairfield:edgeConstraint"       # float[], faceVarying
EDGE_WEIGHT_PRIMVAR = "primvars:hairfield:edgeWeight"       # float[], faceVarying, optional
FACE_CONSTRAINT = "primvars:hairfield:faceConstraint"       # float[], uniform
DENSITY_PRIMVAR = "primvars:hairfield:density"              # float[], hairs/mm², any interpolation
REST = "primvars:rest"                                      # point3f[], vertex: the rest pose
PRIMVARS_NAMESPACE = "primvars:"
PRESET = "hairfield:preset"
PRESET_MOUSE = "mouse"
PRESET_GRASS = "grass"
PRESET_TOKENS = (PRESET_MOUSE, PRESET_GRASS)   # allowedTokens of hairfield:preset (schema.usda)
COUNT = "hairfield:count"
SEED = "hairfield:seed"
EDGE_WEIGHT = "hairfield:edgeWeight"
LIFT_ANGLE = "hairfield:liftAngle"
LENGTH_SCALE = "hairfield:lengthScale"
REGION_BLEND = "hairfield:regionBlend"
GRAVITY = "hairfield:gravity"
ROOT_PATTERN = "hairfield:rootPattern"
ROOT_PATTERN_BLUE_NOISE = "blueNoise"
ROOT_PATTERN_FOLLICLES = "follicles"
ROOT_PATTERN_TOKENS = (ROOT_PATTERN_BLUE_NOISE, ROOT_PATTERN_FOLLICLES)   # allowedTokens (schema.usda)
PROXY_HAIRS = "hairfield:proxyHairs"
BAKE_DIRECTION_MAP = "hairfield:bakeDirectionMap"
DIRECTION_MAP_RESOLUTION = "hairfield:directionMapResolution"
OUTPUT = "hairfield:output"
COMBS = "hairfield:combs"                                   # rel: BasisCurves strokes (SPEC §11)
COMB_WEIGHT = "hairfield:combWeight"
COMBS_SUFFIX = "_combs"                                     # authoring.add_comb's group beside the mesh
DIRECTION_MAP = "hairfield:directionMap"
DENSITY_MAP = "hairfield:densityMap"

# HairFieldRegionAPI on GeomSubsets ----------------------------------------------------------------
REGION_FAMILY = "hairfield:regions"
REGION_DENSITY = "hairfield:density"

# HairTypeAPI:<name> on the Mesh: "hairtype:<name>:<field>" ----------------------------------------
HAIR_TYPE_NAMESPACE = "hairtype"
TYPE_FRACTION = "fraction"
TYPE_LENGTH_MEAN = "lengthMean"
TYPE_LENGTH_STD_DEV = "lengthStdDev"
TYPE_DIAMETER_MEAN = "diameterMean"
TYPE_DIAMETER_STD_DEV = "diameterStdDev"
TYPE_BENDS = "bends"
TYPE_BENDS_MAX = "bendsMax"
TYPE_BEND_ANGLE = "bendAngle"
TYPE_TIP_TAPER = "tipTaper"           # tip diameter / root diameter
TYPE_DROOP = "droop"
TYPE_REGIONS = "regions"
HAIR_TYPE_FIELDS = (TYPE_FRACTION, TYPE_LENGTH_MEAN, TYPE_LENGTH_STD_DEV, TYPE_DIAMETER_MEAN,
                    TYPE_DIAMETER_STD_DEV, TYPE_BENDS, TYPE_BENDS_MAX, TYPE_BEND_ANGLE, TYPE_TIP_TAPER,
                    TYPE_DROOP, TYPE_REGIONS)
HAIR_TYPE_COLOR = "color"             # color3f, display colour of the type (not a scalar field)


def hair_type_attr(name: str, field: str) -> str:
    """``hairtype:<name>:<field>``, the attribute of one HairTypeAPI instance."""
    return f"{HAIR_TYPE_NAMESPACE}:{name}:{field}"


def primvar_base(name: str) -> str:
    """A primvar's name without its ``primvars:`` namespace (what ``UsdGeom.PrimvarsAPI`` takes)."""
    return name.removeprefix(PRIMVARS_NAMESPACE)


# Output (SPEC §5) ----------------------------------------------------------------------------------
HAIR_SUFFIX = "_hair"
CURVES = "curves"
CURVES_CHUNK = "curves_{:04d}"
PROXY_CURVES = "curves_proxy"                # the viewport proxy of all of a mesh's curves (SPEC §13)
GUIDES = "field"
HAIR_TYPE = "primvars:hairType"              # token[], uniform
HAIR_TYPE_ID = "primvars:hairTypeId"         # int[], uniform
ROOT_FACE = "primvars:hairfield:rootFace"    # int[], uniform
ROOT_TRIANGLE = "primvars:hairfield:rootTriangle"        # int3[], uniform
ROOT_BARYCENTRIC = "primvars:hairfield:rootBarycentric"  # float3[], uniform
ROOT_DIRECTION = "primvars:hairfield:rootDirection"      # vector3f[], uniform
ST = "primvars:st"
DISPLAY_COLOR = "primvars:displayColor"

# Validation ----------------------------------------------------------------------------------------
VALIDATOR_KEYWORD = "hairfield"
