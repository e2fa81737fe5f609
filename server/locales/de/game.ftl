# Die Wörter des Spiels (client-wasm): /play gibt sie dem Spiel als
# `data-strings`, `{ $name }` als `{name}` geschrieben. Jede Kennung beginnt
# mit `game-`. Keine Meldung hängt vom Plural einer Zahl ab (die Seite
# erhält einfachen Text). Gegenstände und Orte kommen als ganze Wendungen
# mit Artikel, nach Fall: ohne Endung im Nominativ, `-acc` im Akkusativ;
# die Orte im Dativ ("vor dem Regal").

## Die Seite um die Küche

game-start = Start
game-ready = Sophie ist bereit!
game-canvas-label = Sophies Küche (unten beschrieben)
game-to-survey = Weiter zum Fragebogen
game-keys = Tasten: Pfeil nach oben oder unten für eine Rückmeldung (mit Umschalt: volle Stärke).
game-keys-guidance = Tasten: Pfeil nach oben oder unten für eine Rückmeldung (mit Umschalt: volle Stärke), Pfeil nach links oder rechts, um einen Gegenstand hervorzuheben, Eingabe, um Sophie auf ihn hinzuweisen.
game-keys-object = Tasten: Pfeil nach oben oder unten für eine Rückmeldung (mit Umschalt: volle Stärke), Pfeil nach links oder rechts, um den Gegenstand hervorzuheben, um den es geht, Escape für keinen.
game-score-goal = Punkte: { $points } (Sophie hat den Kuchen in { $steps } Schritten gebacken)
game-score-other = Punkte: { $points } (Sophie hat den Kuchen nicht gebacken)
game-notice-unreachable = Der Server der Studie ist gerade nicht erreichbar. Das Spiel versucht es weiter; bitte prüfen Sie Ihre Verbindung.
game-notice-saving = Das Speichern verzögert sich, aber nichts geht verloren: Das Spiel versucht es weiter. Bitte lassen Sie diese Seite geöffnet.
game-problem = Das Spiel kann nicht weitergehen ({ $why }). Bitte laden Sie die Seite neu; wenn das wieder geschieht, sagen Sie es bitte dem Studienteam.
game-missing = Leider fehlt das Spiel auf dem Server dieser Studie, daher kann es nicht starten. Bitte sagen Sie es dem Studienteam; Neuladen hilft nicht.
game-failed = Leider konnte das Spiel in diesem Browser nicht starten. Bitte laden Sie die Seite neu oder versuchen Sie eine aktuelle Version von Firefox, Chrome, Edge oder Safari.
game-unsupported = Leider kann dieser Browser das Spiel nicht ausführen (es braucht WebAssembly und ein Canvas). Bitte versuchen Sie eine aktuelle Version von Firefox, Chrome, Edge oder Safari.

## Die Statuszeile im Bild

game-loading = Laden
game-loading-footer = Die Küche wird vorbereitet …
game-practice = Übung
game-practice-not-learning = Sophie lernt noch nicht
game-practice-hint = Probieren Sie es aus: Ziehen Sie in der Küche nach oben oder unten, um eine Rückmeldung zu geben. Drücken Sie dann auf Start.
game-practice-hint-mouse = Probieren Sie es aus: Ziehen Sie nach oben oder unten für eine Rückmeldung, klicken Sie mit der rechten Maustaste auf einen Gegenstand, um Sophie zu lenken. Drücken Sie dann auf Start.
game-practice-hint-touch = Probieren Sie es aus: Ziehen Sie nach oben oder unten für eine Rückmeldung, halten Sie einen Finger auf einen Gegenstand, um Sophie zu lenken. Drücken Sie dann auf Start.
game-training-status = Runde { $trial } · Aktionen: { $actions }
game-training-learning = Sophie lernt
game-training-acts = Sophie { $action }
game-training-goal = Der Kuchen ist gebacken! Eine neue Runde beginnt.
game-training-disaster = Oh nein! Eine neue Runde beginnt.
game-training-gaze = Sophie schaut { $object } an
game-training-deciding = Sophie überlegt, was sie als Nächstes tut
game-training-deciding-guidance = Sophie überlegt, was sie als Nächstes tut (Sie können sie lenken)
game-test-status = Test · Schritt { $step }
game-test-title = Sophies Test
game-test-acts = Test: Sophie { $action }
game-test-alone = Test: Sophie backt jetzt allein
game-over = Test vorbei
game-over-score = Punkte: { $points }
game-over-goal = Sophie hat den Kuchen in { $steps } Schritten gebacken.
game-over-disaster = Sophies Test endete in einer Katastrophe.
game-over-truncated = Sophie ist innerhalb der Schrittgrenze nicht fertig geworden.
game-over-footer = { $how } Ihre Punkte: { $points }.
game-broken = Entschuldigung
game-broken-footer = Etwas ist schiefgegangen. Bitte laden Sie die Seite neu.

## Im Bild

game-label-shelf = Regal
game-label-table = Tisch
game-label-oven = Ofen
game-label-sophie = Sophie
game-label-flour-bag = MEHL
game-flash-goal = Geschafft!
game-flash-disaster = Katastrophe
game-feedback-about = { $value } über { $object }
game-feedback-practice = Übung
game-feedback-sent = gesendet

## Die Szene in Worten (die Textalternative unter dem Bild)

game-describe-loading = Die Küche wird geladen.
game-describe-practice = Übung, Sophie lernt noch nicht.
game-describe-trial = Runde { $trial }.
game-describe-test = Test.
game-describe-over = Der Test ist vorbei.
game-describe-goal = Geschafft! Der Kuchen ist gebacken.
game-describe-disaster = Katastrophe!
game-describe-gaze = Sophie schaut { $object } an.
game-describe-highlighted = Hervorgehoben: { $object }.
game-describe-holds = Sophie steht vor { $place } und hält { $object }.
game-describe-empty-handed = Sophie steht mit leeren Händen vor { $place }.
game-describe-on-shelf = Auf dem Regal: { $objects }.
game-describe-on-table = Auf dem Tisch: { $objects }.
game-describe-in-oven = Im Ofen: { $objects }.
game-describe-nothing = nichts
# Ein Gegenstand mit seinem Inhalt: das Blech oder die Schüssel.
game-describe-with-contents = { $object } { $contents }

## Sophies Aktionen, nach ihrem Namen

game-action-left = geht nach links
game-action-right = geht nach rechts
game-action-pick-up = nimmt { $object }
game-action-put-down = stellt { $object } ab
game-action-use = verwendet { $object } für { $target }

## Die Gegenstände und Orte, mit Artikel

game-object-flour = das Mehl
game-object-flour-acc = das Mehl
game-object-eggs = die Eier
game-object-eggs-acc = die Eier
game-object-spoon = der Löffel
game-object-spoon-acc = den Löffel
game-object-bowl = die Schüssel
game-object-bowl-acc = die Schüssel
game-object-tray = das Blech
game-object-tray-acc = das Blech
# "Sophie steht vor ...".
game-place-shelf = dem Regal
game-place-table = dem Tisch
game-place-oven = dem Ofen

## Was das Blech und die Schüssel enthalten

game-contents-empty = (leer)
game-contents-flour = (mit Mehl)
game-contents-eggs = (mit Eiern)
game-contents-batter = (mit Teig)
game-contents-baked = (mit einem gebackenen Kuchen)
game-contents-both = (mit Mehl und Eiern)
game-contents-mixed = (mit gerührtem Teig)
