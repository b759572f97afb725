"""The words the rule-based instruction parser knows, as data.

Every entry maps the words a user may type to the library's canonical category and part
names (ovgrasp_studio.objects.library.categories()). Part words are per category because
the same word means different parts on different objects ("top" is a bottle's cap but a
mug's rim; "handle" is a scissors' "handles"). Add a category or a synonym here, not in code.
"""

from __future__ import annotations

# category -> display name (used in prompts), object aliases, and part -> (display, aliases).
# Aliases are lowercase; hyphens and spaces are interchangeable after normalisation.
VOCABULARY: dict[str, dict] = {
    "bottle": {
        "display": "bottle",
        "aliases": ["bottle", "water bottle", "wine bottle", "plastic bottle", "flask"],
        "parts": {
            "body": ("body", ["body", "belly", "middle", "side", "sides", "base", "bottom"]),
            "neck": ("neck", ["neck", "throat", "shoulder"]),
            "cap": ("cap", ["cap", "top", "lid", "cork", "stopper", "screw cap"]),
        },
    },
    "kettle": {
        "display": "kettle",
        "aliases": ["kettle", "tea kettle", "electric kettle", "stovetop kettle", "whistling kettle"],
        "parts": {
            "body": ("body", ["body", "belly", "side", "sides", "base", "bottom"]),
            "handle": ("handle", ["handle", "grip", "handgrip", "carry handle"]),
            "spout": ("spout", ["spout", "nose", "snout", "pouring spout"]),
            "lid": ("lid", ["lid", "top", "cover", "knob", "lid knob"]),
        },
    },
    "teapot": {
        "display": "teapot",
        "aliases": ["teapot", "tea pot", "ceramic teapot", "china teapot"],
        "parts": {
            "body": ("body", ["body", "belly", "side", "sides", "base", "bottom"]),
            "handle": ("handle", ["handle", "grip", "ear", "loop"]),
            "spout": ("spout", ["spout", "nose", "snout", "pouring spout"]),
            "lid": ("lid", ["lid", "top", "cover", "knob", "finial"]),
        },
    },
    "pitcher": {
        "display": "pitcher",
        "aliases": ["pitcher", "jug", "water jug", "water pitcher", "milk jug", "ewer"],
        "parts": {
            "body": ("body", ["body", "belly", "side", "sides", "base", "bottom"]),
            "handle": ("handle", ["handle", "grip", "ear", "loop"]),
            "spout": ("spout", ["spout", "lip", "pouring lip", "beak", "nose"]),
        },
    },
    "pot": {
        "display": "cooking pot",
        "aliases": ["pot", "cooking pot", "stockpot", "stock pot", "soup pot", "casserole", "dutch oven"],
        "parts": {
            "body": ("body", ["body", "side", "sides", "base", "bottom", "outside"]),
            "handles": ("handles", ["handles", "handle", "side handles", "side handle", "ears", "ear", "loops", "grips"]),
            "lid": ("lid", ["lid", "top", "cover", "knob", "lid knob"]),
        },
    },
    "saucepan": {
        "display": "saucepan",
        "aliases": ["saucepan", "sauce pan", "milk pan", "sauce pot"],
        "parts": {
            "body": ("body", ["body", "side", "sides", "base", "bottom", "outside"]),
            "handle": ("handle", ["handle", "grip", "long handle", "shaft"]),
            "rim": ("rim", ["rim", "edge", "lip", "brim", "top"]),
        },
    },
    "tumbler": {
        "display": "tumbler",
        "aliases": ["tumbler", "drinking glass", "water glass", "glass", "highball glass", "rocks glass"],
        "parts": {
            "body": ("body", ["body", "side", "sides", "outside", "base", "bottom"]),
            "rim": ("rim", ["rim", "lip", "edge", "brim", "mouth", "top"]),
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
            "neck": ("neck", ["neck", "throat", "waist", "narrow part"]),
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
            "rim": ("rim", ["rim", "edge", "lip", "brim", "top"]),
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
            "rim": ("rim", ["rim", "edge", "lip", "brim", "top"]),
            "body": ("body", ["body", "side", "sides", "outside", "base", "bottom"]),
        },
    },
    "box": {
        "display": "box",
        "aliases": ["box", "carton", "crate", "package", "cardboard box"],
        "parts": {
            "lid": ("lid", ["lid", "top", "cover", "flap"]),
            "body": ("body", ["body", "side", "sides", "base", "bottom"]),
        },
    },
    "mug": {
        "display": "mug",
        "aliases": ["mug", "cup", "coffee mug", "coffee cup", "tea cup", "teacup", "tea mug"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "handgrip", "ear", "loop"]),
            "body": ("body", ["body", "side", "sides", "outside", "base", "bottom"]),
            "rim": ("rim", ["rim", "lip", "edge", "brim", "mouth", "top"]),
        },
    },
    "hammer": {
        "display": "hammer",
        "aliases": ["hammer", "mallet", "claw hammer"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "shaft", "haft", "helve"]),
            "head": ("head", ["head", "hammerhead", "face", "claw", "top"]),
        },
    },
    "scissors": {
        "display": "pair of scissors",
        "aliases": ["scissors", "pair of scissors", "shears"],
        "parts": {
            "handles": ("handles", ["handles", "handle", "grip", "grips", "finger holes", "finger loops",
                                    "loops", "rings", "bows"]),
            "blades": ("blades", ["blades", "blade", "tip", "tips", "point", "edge", "edges", "jaws"]),
        },
    },
    "tshape": {
        "display": "T-shaped part",
        "aliases": ["t-shaped part", "t-shaped object", "t-shaped piece", "t-shaped block", "t-shape",
                    "t-piece", "t-block", "tshape", "tee", "t-shaped"],
        "parts": {
            "stem": ("stem", ["stem", "leg", "upright", "post", "vertical bar", "long bar", "bottom bar"]),
            "bar": ("bar", ["bar", "crossbar", "cross-bar", "top bar", "crosspiece", "cross piece",
                            "horizontal bar", "arms", "arm", "top"]),
        },
    },
    "pan": {
        "display": "frying pan",
        "aliases": ["pan", "frying pan", "frypan", "skillet", "wok"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "shaft"]),
            "pan": ("pan", ["pan", "body", "base", "bottom", "rim", "edge", "side", "bowl", "cooking surface"]),
        },
    },
    "spatula": {
        "display": "spatula",
        "aliases": ["spatula", "turner", "flipper", "egg flip"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "shaft"]),
            "blade": ("blade", ["blade", "head", "paddle", "flat end", "end", "tip"]),
        },
    },
    "knife": {
        "display": "knife",
        "aliases": ["knife", "kitchen knife", "chef's knife", "chef knife", "cleaver", "dagger"],
        "parts": {
            "handle": ("handle", ["handle", "grip", "hilt", "haft"]),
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
                "top", "bottom", "side", "end", "arm", "leg", "ear", "loop", "bristles", "cork", "stopper", "mouth"]
