"""The words the rule-based instruction parser knows, as data.

Every entry maps the words a user may type to the library's canonical category and part
names (ovgrasp_studio.objects.library.categories()). Part words are per category because
the same word means different parts on different objects ("top" is a bottle's cap but a
mug's rim; "handle" is a scissors' "handles"). Add a category or a synonym here, not in code.
The held-out synonyms of objects/splits.py never go here: they test words the project never saw.
"""

from __future__ import annotations

# category -> display name (used in prompts), object aliases, and part -> (display, aliases).
# Aliases are lowercase; hyphens and spaces are interchangeable after normalisation.
VOCABULARY: dict[str, dict] = {
    "bottle": {
        "display": "bottle",
        "aliases": ["bottle", "water bottle", "wine bottle", "plastic bottle"],
        "parts": {
            "body": ("body", ["body", "belly", "middle", "side", "sides", "base", "bottom"]),
            "neck": ("neck", ["neck", "shoulder"]),
            "cap": ("cap", ["cap", "top", "lid", "cork", "screw cap"]),
        },
    },
    "kettle": {
        "display": "kettle",
        "aliases": ["kettle", "tea kettle", "electric kettle", "stovetop kettle", "whistling kettle"],
        "parts": {
            "body": ("body", ["body", "belly", "side", "sides", "base", "bottom"]),
            "handle": ("handle", ["handle", "grip", "handgrip", "carry handle"]),
            "spout": ("spout", ["spout", "nose", "snout", "pouring spout"]),
            "lid": ("lid", ["lid", "top", "knob", "lid knob"]),
        },
    },
    "teapot": {
        "display": "teapot",
        "aliases": ["teapot", "tea pot", "ceramic teapot", "china teapot"],
        "parts": {
            "body": ("body", ["body", "belly", "side", "sides", "base", "bottom"]),
            "handle": ("handle", ["handle", "grip", "ear"]),
            "spout": ("spout", ["spout", "nose", "snout", "pouring spout"]),
            "lid": ("lid", ["lid", "top", "knob", "finial"]),
        },
    },
    "pitcher": {
        "display": "pitcher",
        "aliases": ["pitcher", "jug", "water jug", "water pitcher", "milk jug", "ewer"],
        "parts": {
            "body": ("body", ["body", "belly", "side", "sides", "base", "bottom"]),
            "handle": ("handle", ["handle", "grip", "ear"]),
            "spout": ("spout", ["spout", "lip", "pouring lip", "beak", "nose"]),
        },
    },
    "pot": {
        "display": "cooking pot",
        "aliases": ["pot", "cooking pot", "stockpot", "stock pot", "soup pot", "casserole", "dutch oven"],
        "parts": {
            "body": ("body", ["body", "side", "sides", "base", "bottom", "outside"]),
            "handles": ("handles", ["handles", "handle", "side handles", "side handle", "ears", "ear", "loops", "grips"]),
            "lid": ("lid", ["lid", "top", "knob", "lid knob"]),
        },
    },
    "saucepan": {
        "display": "saucepan",
        "aliases": ["saucepan", "sauce pan", "milk pan", "sauce pot"],
        "parts": {
            "body": ("body", ["body", "side", "sides", "base", "bottom", "outside"]),
            "handle": ("handle", ["handle", "grip", "long handle", "shaft"]),
            "rim": ("rim", ["rim", "edge", "lip", "top"]),
        },
    },
    "tumbler": {
        "display": "tumbler",
        "aliases": ["tumbler", "drinking glass", "water glass", "glass", "highball glass", "rocks glass"],
        "parts": {
            "body": ("body", ["body", "side", "sides", "outside", "base", "bottom"]),
            "rim": ("rim", ["rim", "lip", "edge", "mouth", "top"]),
        },
    },
    "wineglass": {
        "display": "wine glass",
        "aliases": ["wine glass", "wineglass", "goblet", "stemmed glass", "stemware"],
        "parts": {
            "bowl": ("bowl", ["bowl", "cup", "body", "rim", "top"]),
            "stem": ("stem", ["stem", "shaft", "leg", "neck"]),
            "base": ("base", ["base", "foot", "bottom", "stand"]),
        },
    },
    "vase": {
        "display": "vase",
        "aliases": ["vase", "flower vase", "bud vase", "urn"],
        "parts": {
            "body": ("body", ["body", "belly", "side", "sides", "base", "bottom"]),
            "neck": ("neck", ["neck", "waist", "narrow part"]),
            "rim": ("rim", ["rim", "lip", "mouth", "top", "edge", "opening"]),
        },
    },
    "watering_can": {
        "display": "watering can",
        "aliases": ["watering can", "watering pot", "sprinkling can", "garden watering can"],
        "parts": {
            "body": ("body", ["body", "tank", "side", "sides", "base", "bottom"]),
            "handle": ("handle", ["handle", "grip", "handgrip", "carry handle"]),
            "spout": ("spout", ["spout", "rose", "nozzle", "tube", "neck"]),
        },
    },
    "bucket": {
        "display": "bucket",
        "aliases": ["bucket", "pail", "plastic bucket", "mop bucket"],
        "parts": {
            "body": ("body", ["body", "side", "sides", "wall", "base", "bottom", "outside"]),
            "handle": ("handle", ["handle", "bail", "bail handle", "grip", "wire handle"]),
            "rim": ("rim", ["rim", "edge", "lip", "top"]),
        },
    },
    "spray_bottle": {
        "display": "spray bottle",
        "aliases": ["spray bottle", "sprayer", "trigger sprayer", "trigger spray bottle", "plant mister", "mister"],
        "parts": {
            "body": ("body", ["body", "bottle", "side", "sides", "base", "bottom"]),
            "neck": ("neck", ["neck", "collar", "screw collar", "closure", "cap"]),
            "trigger": ("trigger", ["trigger", "lever", "trigger lever", "squeeze trigger"]),
            "nozzle": ("nozzle", ["nozzle", "sprayer head", "spray head", "head", "spout", "tip"]),
        },
    },
    "bowl": {
        "display": "bowl",
        "aliases": ["bowl", "salad bowl", "soup bowl"],
        "parts": {
            "rim": ("rim", ["rim", "edge", "lip", "top"]),
            "body": ("body", ["body", "side", "sides", "outside", "base", "bottom"]),
        },
    },
    "box": {
        "display": "box",
        "aliases": ["box", "crate", "package", "cardboard box"],
        "parts": {
            "lid": ("lid", ["lid", "top", "flap"]),
            "body": ("body", ["body", "side", "sides", "base", "bottom"]),
        },
    },
    "mug": {
        "display": "mug",
        "aliases": ["mug", "cup", "coffee mug", "coffee cup", "tea cup", "tea mug"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "handgrip", "ear"]),
            "body": ("body", ["body", "side", "sides", "outside", "base", "bottom"]),
            "rim": ("rim", ["rim", "lip", "edge", "mouth", "top"]),
        },
    },
    "hammer": {
        "display": "hammer",
        "aliases": ["hammer", "claw hammer"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "shaft", "haft"]),
            "head": ("head", ["head", "hammerhead", "face", "claw", "top"]),
        },
    },
    "screwdriver": {
        "display": "screwdriver",
        "aliases": ["screwdriver", "screw driver", "flathead screwdriver", "flat-head screwdriver",
                    "phillips screwdriver", "slotted screwdriver"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "handgrip", "butt"]),
            "shaft": ("shaft", ["shaft", "shank", "blade", "rod", "stem", "metal rod"]),
            "tip": ("tip", ["tip", "point", "bit", "end", "working end"]),
        },
    },
    "wrench": {
        "display": "wrench",
        "aliases": ["wrench", "spanner", "combination wrench", "open-end wrench", "open end wrench",
                    "combination spanner"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "shank", "shaft", "middle"]),
            "jaw": ("jaw", ["jaw", "jaws", "head", "open end", "ring", "box end", "ring end", "end", "mouth"]),
        },
    },
    "spoon": {
        "display": "spoon",
        "aliases": ["spoon", "tablespoon", "teaspoon", "soup spoon", "dessert spoon", "table spoon"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "stem", "shank"]),
            "bowl": ("bowl", ["bowl", "scoop", "head", "cup"]),
        },
    },
    "fork": {
        "display": "fork",
        "aliases": ["fork", "dinner fork", "table fork", "salad fork", "dessert fork"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "stem", "shank"]),
            "tines": ("tines", ["tines", "tine", "prongs", "prong", "head", "points", "teeth"]),
        },
    },
    "ladle": {
        "display": "ladle",
        "aliases": ["ladle", "soup ladle", "serving ladle", "dipper"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "stem", "shaft", "hook"]),
            "bowl": ("bowl", ["bowl", "cup", "scoop", "head", "rim", "ladle bowl"]),
        },
    },
    "toothbrush": {
        "display": "toothbrush",
        "aliases": ["toothbrush", "tooth brush", "tooth-brush", "manual toothbrush"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "stem", "neck"]),
            "head": ("head", ["head", "bristles", "brush head", "brush", "tufts", "top"]),
        },
    },
    "paintbrush": {
        "display": "paintbrush",
        "aliases": ["paintbrush", "paint brush", "paint-brush", "decorating brush", "wall brush", "brush"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "stem", "shaft"]),
            "ferrule": ("ferrule", ["ferrule", "metal band", "metal part", "collar", "band", "neck"]),
            "bristles": ("bristles", ["bristles", "bristle", "hairs", "hair", "brush head", "head", "tip", "tuft"]),
        },
    },
    "flashlight": {
        "display": "flashlight",
        "aliases": ["flashlight", "flash light", "torch", "electric torch", "pocket torch", "flash-light"],
        "parts": {
            "body": ("body", ["body", "barrel", "tube", "shaft", "middle", "handle", "grip"]),
            "head": ("head", ["head", "lens", "bezel", "reflector", "light end"]),
            "tail": ("tail", ["tail", "tail cap", "end cap", "cap", "switch", "button", "butt"]),
        },
    },
    "dumbbell": {
        "display": "dumbbell",
        "aliases": ["dumbbell", "dumb-bell", "dumbell", "hand weight", "hex dumbbell", "free weight"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "bar", "middle", "handgrip"]),
            "weights": ("weights", ["weights", "weight", "ends", "end", "heads", "head", "plates", "bells",
                                    "hex ends"]),
        },
    },
    "rolling_pin": {
        "display": "rolling pin",
        "aliases": ["rolling pin", "rolling-pin", "rollingpin", "dough roller", "pastry roller"],
        "parts": {
            "handles": ("handles", ["handles", "handle", "grips", "grip", "ends", "end", "knobs"]),
            "roller": ("roller", ["roller", "barrel", "cylinder", "body", "middle", "drum", "pin"]),
        },
    },
    "axe": {
        "display": "axe",
        "aliases": ["axe", "ax", "hatchet", "hand axe", "camp axe", "hand ax"],
        "parts": {
            "handle": ("handle", ["handle", "haft", "shaft", "grip"]),
            "head": ("head", ["head", "blade", "axehead", "axe head", "edge", "bit", "poll", "cutting edge"]),
        },
    },
    "scissors": {
        "display": "pair of scissors",
        "aliases": ["scissors", "pair of scissors"],
        "parts": {
            "handles": ("handles", ["handles", "handle", "grip", "grips", "finger holes", "finger loops",
                                    "loops", "rings"]),
            "blades": ("blades", ["blades", "blade", "tip", "tips", "point", "edge", "edges", "jaws"]),
        },
    },
    "tshape": {
        "display": "T-shaped part",
        "aliases": ["t-shaped part", "t-shaped object", "t-shaped piece", "t-shaped block", "t-shape",
                    "t-piece", "t-block", "tshape", "tee", "t-shaped"],
        "parts": {
            "stem": ("stem", ["stem", "leg", "upright", "post", "vertical bar", "long bar", "bottom bar"]),
            "bar": ("bar", ["bar", "crossbar", "cross-bar", "top bar", "cross piece",
                            "horizontal bar", "arms", "arm", "top"]),
        },
    },
    "pan": {
        "display": "frying pan",
        "aliases": ["pan", "frying pan", "skillet", "wok"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "shaft"]),
            "pan": ("pan", ["pan", "body", "base", "bottom", "rim", "edge", "side", "bowl"]),
        },
    },
    "spatula": {
        "display": "spatula",
        "aliases": ["spatula", "turner", "flipper"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "shaft"]),
            "blade": ("blade", ["blade", "head", "flat end", "end", "tip"]),
        },
    },
    "knife": {
        "display": "knife",
        "aliases": ["knife", "kitchen knife", "chef's knife", "chef knife", "dagger"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "haft"]),
            "blade": ("blade", ["blade", "edge", "cutting edge", "tip", "point"]),
        },
    },
}

# relation -> the words that name it. Resolving a relation (which instance is "left") is the
# scene's job; the parser only names it.
RELATIONS: dict[str, list[str]] = {
    "left": ["left", "leftmost", "left-most", "left-hand", "on the left", "to the left"],
    "right": ["right", "rightmost", "right-most", "right-hand", "on the right", "to the right"],
    "front": ["front", "frontmost", "in front", "at the front", "front-most"],
    "back": ["back", "rear", "rearmost", "at the back", "in the back", "behind", "backmost"],
    "nearest": ["nearest", "closest", "nearer", "closer", "nearest to me", "closest to me"],
    "largest": ["largest", "biggest", "large", "big", "larger", "bigger", "huge"],
    "smallest": ["smallest", "small", "smaller", "tiny", "little", "littlest"],
}

# Words that introduce the part a hand should hold: "by its handle", "at the neck", "on the lid",
# "using its handle", "with the grip", "near the spout".
PART_PREPOSITIONS = ["by", "at", "on", "from", "around", "near", "using", "with", "via", "holding", "gripping",
                     "grabbing", "grasping"]
DETERMINERS = ["the", "its", "their", "a", "an", "his", "her", "this", "that", "these", "those", "my", "your",
               "one", "some", "any", "each", "both", "of"]
# Words around the noun phrases that name nothing: the request, politeness, the robot.
FILLER = ["please", "kindly", "could", "can", "would", "will", "you", "i", "we", "want", "need", "like", "to",
          "me", "us", "for", "robot", "now", "then", "go", "and", "just", "try", "carefully", "gently", "slowly",
          "firmly", "quickly", "grasp", "grab", "pick", "up", "take", "hold", "lift", "get", "seize", "pinch",
          "carry", "pull", "move", "fetch", "bring", "raise", "catch", "clutch", "grip", "hand", "pass", "give",
          "it", "let", "lets", "let's", "hello", "hi", "hey", "thanks", "thank", "ok", "okay", "do", "should",
          "must", "over", "there", "here", "that", "object", "thing", "item"]
# Words after which another object is named for reference, not as a part: "the mug next to the bowl".
REFERENCE_WORDS = ["next", "beside", "besides", "between", "under", "inside", "in", "into", "onto", "than", "near"]
# Part words of objects the library does not have (open vocabulary: "the kettle spout", "the
# pot's knob"); a trailing one in a single noun phrase is read as its part.
COMMON_PARTS = ["handle", "handles", "spout", "lid", "rim", "neck", "cap", "head", "blade", "base", "stem", "knob",
                "shaft", "tip", "tines", "grip", "trigger", "nozzle", "bail", "chuck", "jaw", "body", "bowl", "edge",
                "top", "bottom", "side", "end", "arm", "leg", "ear", "bristles", "cork", "stopper", "mouth"]
